// A progress bar on stderr for long work: redrawn in place on a terminal, a few plain lines
// otherwise (so logs and CI output stay short).
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace drtr::cli {

class ProgressBar {
 public:
  ProgressBar(std::string label, long total)
      : label_(std::move(label)), total_(total > 0 ? total : 1), tty_(::isatty(2) != 0),
        start_(std::chrono::steady_clock::now()) {}

  ~ProgressBar() { finish(); }

  void update(long done) {
    if (finished_) return;
    done_ = done;
    const int percent = static_cast<int>(100 * done / total_);
    if (tty_) {
      const auto now = std::chrono::steady_clock::now();
      if (done < total_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
      last_draw_ = now;
      const int width = 30, filled = width * percent / 100;
      std::fprintf(stderr, "\r%s [%s%s] %3d%% %ld/%ld %.1fs", label_.c_str(),
                   std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                   percent, done, total_, elapsed());
      std::fflush(stderr);
    } else if (percent >= next_percent_) {
      std::fprintf(stderr, "%s: %d%% (%ld/%ld, %.1f s)\n", label_.c_str(), percent, done, total_,
                   elapsed());
      next_percent_ = percent + 25;
    }
  }

  void finish() {
    if (finished_) return;
    finished_ = true;
    if (tty_) std::fprintf(stderr, "\n");
  }

  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::string label_;
  long total_;
  long done_ = 0;
  bool tty_;
  bool finished_ = false;
  int next_percent_ = 0;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace drtr::cli
