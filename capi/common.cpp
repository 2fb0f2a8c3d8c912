// C ABI: version, capabilities, status and category strings, and the message/error helpers
// declared in internal.hpp.
#include "semsafe/version.hpp"

// The project version as CMake configured it; the header's macros must agree (checked below).
namespace {
constexpr unsigned kProjectVersionNumber = SEMSAFE_VERSION_NUMBER;
constexpr const char* kProjectVersionString = SEMSAFE_VERSION_STRING;
}  // namespace
#undef SEMSAFE_VERSION_MAJOR
#undef SEMSAFE_VERSION_MINOR
#undef SEMSAFE_VERSION_PATCH
#undef SEMSAFE_VERSION_NUMBER
#undef SEMSAFE_VERSION_STRING

#include "semsafe.h"

#include <Eigen/Core>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <string>
#include <utility>

#include "internal.hpp"

static_assert(kProjectVersionNumber == SEMSAFE_VERSION_NUMBER,
              "capi/semsafe.h SEMSAFE_VERSION_* macros differ from the CMake project version");

namespace semsafe::capi {

void vformat(char* buf, std::size_t cap, const char* fmt, va_list ap) noexcept {
  if (buf == nullptr || cap == 0) return;
  const int r = std::vsnprintf(buf, cap, fmt, ap);
  if (r < 0) buf[0] = '\0';
}

void format(char* buf, std::size_t cap, const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  vformat(buf, cap, fmt, ap);
  va_end(ap);
}

semsafe_status_t report(char* buf, std::size_t cap, semsafe_status_t st, const char* fmt, ...) noexcept {
  va_list ap;
  va_start(ap, fmt);
  vformat(buf, cap, fmt, ap);
  va_end(ap);
  return st;
}

semsafe_status_t status_of(semsafe::ErrorCode c) noexcept {
  switch (c) {
    case semsafe::ErrorCode::kInvalidArgument: return SEMSAFE_ERR_INVALID_ARGUMENT;
    case semsafe::ErrorCode::kSizeMismatch: return SEMSAFE_ERR_SIZE_MISMATCH;
    case semsafe::ErrorCode::kNotFinite: return SEMSAFE_ERR_NOT_FINITE;
    case semsafe::ErrorCode::kParse: return SEMSAFE_ERR_PARSE;
    case semsafe::ErrorCode::kIo: return SEMSAFE_ERR_IO;
    case semsafe::ErrorCode::kCapacity: return SEMSAFE_ERR_CAPACITY;
  }
  return SEMSAFE_ERR_INTERNAL;
}

void fail(semsafe_status_t st, std::string msg) { throw CapiError{st, std::move(msg)}; }

bool rotation_ok(const Eigen::Matrix3d& R) {
  return ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-6) &&
         std::abs(R.determinant() - 1.0) <= 1e-6;
}

}  // namespace semsafe::capi

extern "C" {

// --- version, status ---------------------------------------------------------------------------

uint32_t semsafe_version(void) { return kProjectVersionNumber; }
const char* semsafe_version_string(void) { return kProjectVersionString; }
uint32_t semsafe_abi_version(void) { return SEMSAFE_ABI_VERSION; }
uint32_t semsafe_capabilities(void) {
  return SEMSAFE_CAP_VELOCITY_FILTER | SEMSAFE_CAP_TORQUE_FILTER | SEMSAFE_CAP_URDF | SEMSAFE_CAP_SIMULATOR | SEMSAFE_CAP_SCENE;
}

const char* semsafe_status_string(semsafe_status_t status) {
  switch (status) {
    case SEMSAFE_OK: return "SEMSAFE_OK: success";
    case SEMSAFE_ERR_NULL_ARGUMENT: return "SEMSAFE_ERR_NULL_ARGUMENT: a required pointer was NULL";
    case SEMSAFE_ERR_INVALID_ARGUMENT: return "SEMSAFE_ERR_INVALID_ARGUMENT: an argument is out of its valid range";
    case SEMSAFE_ERR_SIZE_MISMATCH: return "SEMSAFE_ERR_SIZE_MISMATCH: an array has the wrong length";
    case SEMSAFE_ERR_NOT_FINITE: return "SEMSAFE_ERR_NOT_FINITE: an input contains NaN or Inf";
    case SEMSAFE_ERR_PARSE: return "SEMSAFE_ERR_PARSE: a file or string could not be parsed or validated";
    case SEMSAFE_ERR_IO: return "SEMSAFE_ERR_IO: a file could not be read or written";
    case SEMSAFE_ERR_CAPACITY: return "SEMSAFE_ERR_CAPACITY: a capacity declared at set-up was exceeded";
    case SEMSAFE_ERR_INTERNAL: return "SEMSAFE_ERR_INTERNAL: internal error (please report)";
    case SEMSAFE_ERR_OUT_OF_MEMORY: return "SEMSAFE_ERR_OUT_OF_MEMORY: memory allocation failed";
    case SEMSAFE_ERR_WRONG_STATE: return "SEMSAFE_ERR_WRONG_STATE: the call is not valid in the object's current state";
    case SEMSAFE_ERR_PROTECTIVE_STOP: return "SEMSAFE_ERR_PROTECTIVE_STOP: a protective stop is latched; the command brakes until semsafe_filter_reset_protective_stop()";
    case SEMSAFE_STATUS_FORCE_INT32:
    case SEMSAFE_STATUS_FORCE_INT32_MIN: break;
  }
  return "SEMSAFE_ERR_UNKNOWN: unknown status code";
}

const char* semsafe_category_name(semsafe_category_t category) {
  switch (category) {
    case SEMSAFE_CATEGORY_LIMIT: return "C_lim";
    case SEMSAFE_CATEGORY_SELF: return "C_self";
    case SEMSAFE_CATEGORY_ENVIRONMENT: return "C_env";
    case SEMSAFE_CATEGORY_SEMANTIC: return "C_sem";
    case SEMSAFE_CATEGORY_FORCE_INT32:
    case SEMSAFE_CATEGORY_FORCE_INT32_MIN: break;
  }
  return "unknown";
}

}  // extern "C"
