/* semsafe.h — the stable C ABI of semsafe (C99, also valid C++).
 *
 * Conventions (see capi/README.md): every exported symbol starts with semsafe_, every type with
 * semsafe_ and ends in _t, every constant with SEMSAFE_. Functions return a semsafe_status_t;
 * handles are opaque; destroy functions accept NULL. Units are SI (m, rad, s, N, N·m).
 */
#ifndef SEMSAFE_H
#define SEMSAFE_H

#include <stddef.h>
#include <stdint.h>

#if defined(_WIN32)
#  if defined(SEMSAFE_BUILDING_LIBRARY)
#    define SEMSAFE_API __declspec(dllexport)
#  else
#    define SEMSAFE_API __declspec(dllimport)
#  endif
#else
#  define SEMSAFE_API __attribute__((visibility("default")))
#endif

#define SEMSAFE_ABI_VERSION 1

#ifdef __cplusplus
extern "C" {
#endif

/* Status codes. Values are stable and never reused. */
typedef enum semsafe_status_t {
  SEMSAFE_OK = 0,
  SEMSAFE_ERR_NULL_ARGUMENT = 1,
  SEMSAFE_ERR_INVALID_ARGUMENT = 2,
  SEMSAFE_ERR_SIZE_MISMATCH = 3,
  SEMSAFE_ERR_NOT_FINITE = 4,
  SEMSAFE_ERR_PARSE = 5,
  SEMSAFE_ERR_IO = 6,
  SEMSAFE_ERR_CAPACITY = 7,
  SEMSAFE_ERR_INTERNAL = 8
} semsafe_status_t;

/* Library version as MAJOR*10000 + MINOR*100 + PATCH. Thread-safe, allocation-free. */
SEMSAFE_API uint32_t semsafe_version(void);
/* Library version as a static string, e.g. "0.1.0". Thread-safe, allocation-free. */
SEMSAFE_API const char* semsafe_version_string(void);
/* ABI generation; changes only on an incompatible ABI change. Thread-safe, allocation-free. */
SEMSAFE_API uint32_t semsafe_abi_version(void);
/* A static, human-readable name for a status code ("SEMSAFE_ERR_PARSE: ..."); never NULL. */
SEMSAFE_API const char* semsafe_status_string(semsafe_status_t status);

#ifdef __cplusplus
}
#endif
#endif /* SEMSAFE_H */
