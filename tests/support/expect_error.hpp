// expect_error: a test helper that runs a callable and checks the drtr::Error it throws.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "drtr/core/error.hpp"

namespace drtr::test {

/// Runs f, expects drtr::Error of `code` whose message contains every one of `parts`.
inline void expect_error(const std::function<void()>& f, ErrorCode code,
                         const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "expected drtr::Error (" << to_string(code) << "), nothing was thrown";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.code(), code) << "got '" << to_string(e.code()) << "': " << what;
    for (const auto& part : parts)
      EXPECT_NE(what.find(part), std::string::npos) << "message lacks '" << part << "': " << what;
  }
}

}  // namespace drtr::test
