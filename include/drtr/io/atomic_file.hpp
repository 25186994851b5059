// drtr/io/atomic_file.hpp: writing a file so that it is either complete or absent.
//
// Writers never leave half-written files: bytes go to a temporary name in the same folder, are
// flushed to disk (fsync), and the temporary is renamed over the target (rename(2) is atomic on
// POSIX file systems); the folder is fsynced so the rename itself survives a crash.
#pragma once

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"

namespace drtr {

namespace detail {
inline std::string errno_text() { return std::strerror(errno); }

inline void fsync_directory(const std::filesystem::path& dir) {
  const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return;  // some file systems do not allow opening folders; the rename still holds
  ::fsync(fd);
  ::close(fd);
}
}  // namespace detail

/// Writes `size` bytes to `path` atomically. Throws Error(kIo) naming the path and the reason;
/// on failure the target is untouched and no temporary is left behind.
inline void write_file_atomically(const std::string& path, const void* data, std::size_t size) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const fs::path tmp = target.parent_path() /
                       ("." + target.filename().string() + ".tmp" + std::to_string(::getpid()));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0)
    throw Error(ErrorCode::kIo, path + ": cannot create temporary file: " + detail::errno_text());
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  std::size_t written = 0;
  while (written < size) {
    const ssize_t n = ::write(fd, bytes + written, size - written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = detail::errno_text();
      ::close(fd);
      ::unlink(tmp.c_str());
      throw Error(ErrorCode::kIo, path + ": write failed: " + why);
    }
    written += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string why = detail::errno_text();
    ::unlink(tmp.c_str());
    throw Error(ErrorCode::kIo, path + ": flushing to disk failed: " + why);
  }
  if (::rename(tmp.c_str(), target.c_str()) != 0) {
    const std::string why = detail::errno_text();
    ::unlink(tmp.c_str());
    throw Error(ErrorCode::kIo, path + ": rename into place failed: " + why);
  }
  detail::fsync_directory(target.parent_path());
}

inline void write_file_atomically(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  write_file_atomically(path, bytes.data(), bytes.size());
}

inline void write_file_atomically(const std::string& path, const std::string& text) {
  write_file_atomically(path, text.data(), text.size());
}

/// Reads a whole file. Throws Error(kIo) naming the path when it cannot be opened or read.
inline std::vector<std::uint8_t> read_file_bytes(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw Error(ErrorCode::kIo, path + ": cannot open: " + detail::errno_text());
  std::vector<std::uint8_t> out;
  std::uint8_t buffer[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const std::string why = detail::errno_text();
      ::close(fd);
      throw Error(ErrorCode::kIo, path + ": read failed: " + why);
    }
    if (n == 0) break;
    out.insert(out.end(), buffer, buffer + n);
  }
  ::close(fd);
  return out;
}

}  // namespace drtr
