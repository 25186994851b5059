// drtr/core/error.hpp: the one exception type of the library.
//
// Every function that can be handed bad input (a file, a byte stream, a parameter from a user)
// reports it by throwing drtr::Error with a code and a message that names the input and the
// problem. Functions on hot paths that cannot fail by input do not throw.
#pragma once

#include <stdexcept>
#include <string>

namespace drtr {

/// What kind of problem an Error reports, for callers that react differently per kind.
enum class ErrorCode {
  kInvalidArgument,  ///< a parameter or option is out of its documented domain
  kIo,               ///< a file could not be opened, read, written or renamed
  kFormat,           ///< bytes are not of the expected format (bad signature, wrong size, ...)
  kTruncated,        ///< input ended before a complete record
  kInconsistent,     ///< well-formed input whose content contradicts itself (time order, sizes)
  kMissing,          ///< a required file, column or record is absent
  kNumerical,        ///< NaN/Inf where a finite value is required, or a failed decomposition
};

inline const char* to_string(ErrorCode code) {
  switch (code) {
    case ErrorCode::kInvalidArgument: return "invalid argument";
    case ErrorCode::kIo: return "i/o error";
    case ErrorCode::kFormat: return "format error";
    case ErrorCode::kTruncated: return "truncated input";
    case ErrorCode::kInconsistent: return "inconsistent input";
    case ErrorCode::kMissing: return "missing input";
    case ErrorCode::kNumerical: return "numerical error";
  }
  return "error";
}

/// The exception thrown for bad input. what() is a complete sentence for a user.
class Error : public std::runtime_error {
 public:
  Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const noexcept { return code_; }

 private:
  ErrorCode code_;
};

/// Throws Error(code, message) unless condition holds.
inline void ensure(bool condition, ErrorCode code, const std::string& message) {
  if (!condition) throw Error(code, message);
}

}  // namespace drtr
