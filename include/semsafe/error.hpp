#pragma once
// Errors of the C++ API.
//
// Set-up functions (loading models, creating filters, parsing scenes) report bad input by throwing
// semsafe::Error with a precise message; the C ABI converts it into a status code and a last-error
// message. Real-time functions (every step/solve/compute call) never throw: they return a status.
#include <stdexcept>
#include <string>

namespace semsafe {

enum class ErrorCode {
  kInvalidArgument,  // a value out of its valid range, an unknown name, a malformed description
  kSizeMismatch,     // an array or matrix of the wrong size
  kNotFinite,        // NaN or Inf where a finite number is required
  kParse,            // a file or string that could not be parsed or validated
  kIo,               // a file that could not be read
  kCapacity,         // a declared capacity exceeded
};

class Error : public std::runtime_error {
 public:
  Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const noexcept { return code_; }

 private:
  ErrorCode code_;
};

}  // namespace semsafe
