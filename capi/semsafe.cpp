// Implementation of the C ABI declared in semsafe.h. No C++ exception crosses this boundary.
#include "semsafe.h"

#include "semsafe/version.hpp"

extern "C" {

uint32_t semsafe_version(void) { return SEMSAFE_VERSION_NUMBER; }
const char* semsafe_version_string(void) { return SEMSAFE_VERSION_STRING; }
uint32_t semsafe_abi_version(void) { return SEMSAFE_ABI_VERSION; }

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
  }
  return "SEMSAFE_ERR_UNKNOWN: unknown status code";
}

}  // extern "C"
