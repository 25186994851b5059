// Runs the drtr program as a user would, capturing exit code, stdout and stderr.
#pragma once

#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include "test_data.hpp"

namespace drtr::test {

struct ProgramResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

/// What a shell command that ran drtr into `out` and `err` did (a signal's death as 128 + signal).
inline ProgramResult result_of(const std::string& command, const std::string& out, const std::string& err) {
  const int status = std::system(command.c_str());
  ProgramResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = slurp(out);
  result.err = slurp(err);
  return result;
}

/// Runs `drtr <args>` (args already shell-quoted) and returns what it did.
inline ProgramResult run_drtr(const std::string& args) {
  ScratchDir dir("run");
  const std::string out = dir.file("stdout"), err = dir.file("stderr");
  return result_of(std::string("'") + DRTR_PROGRAM + "' " + args + " >'" + out + "' 2>'" + err + "' </dev/null",
                   out, err);
}

inline std::string quote(const std::string& s) { return "'" + s + "'"; }

/// Runs `drtr <args>` and sends it SIGINT once its progress line of the first scan, "(1/", is on
/// stderr (so never before its handler is installed); returns what it did.
inline ProgramResult run_drtr_interrupted(const std::string& args) {
  ScratchDir dir("run_interrupted");
  const std::string out = dir.file("stdout"), err = dir.file("stderr"), script = dir.file("interrupt.sh");
  std::ofstream(script) << "'" << DRTR_PROGRAM << "' " << args << " >'" << out << "' 2>'" << err
                        << "' </dev/null &\npid=$!\nuntil grep -q '(1/' '" << err
                        << "' 2>/dev/null; do sleep 0.02; done\nkill -INT $pid\nwait $pid\n";
  return result_of("sh '" + script + "'", out, err);
}

}  // namespace drtr::test
