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

/// Runs `drtr <args>` (args already shell-quoted) and returns what it did.
inline ProgramResult run_drtr(const std::string& args) {
  ScratchDir dir("run");
  const std::string out = dir.file("stdout"), err = dir.file("stderr");
  const std::string command =
      std::string("'") + DRTR_PROGRAM + "' " + args + " >'" + out + "' 2>'" + err + "' </dev/null";
  const int status = std::system(command.c_str());
  ProgramResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = slurp(out);
  result.err = slurp(err);
  return result;
}

inline std::string quote(const std::string& s) { return "'" + s + "'"; }

}  // namespace drtr::test
