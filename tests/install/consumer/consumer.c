/* A minimal C99 program against the installed semsafe C ABI. */
#include <semsafe.h>
#include <stdio.h>
#include <string.h>

int main(void) {
  if (semsafe_abi_version() != SEMSAFE_ABI_VERSION) {
    printf("ABI mismatch: header %d, library %u\n", SEMSAFE_ABI_VERSION, (unsigned)semsafe_abi_version());
    return 1;
  }
  if (strncmp(semsafe_status_string(SEMSAFE_ERR_PARSE), "SEMSAFE_ERR_PARSE", 17) != 0) return 2;
  printf("semsafe %s (ABI %u)\n", semsafe_version_string(), (unsigned)semsafe_abi_version());
  return 0;
}
