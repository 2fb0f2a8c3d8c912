/* A minimal C99 program against the installed semsafe C ABI: version check against the header,
 * then (given the installed models directory) a cell, a filter and one step. */
#include <semsafe.h>
#include <stdio.h>
#include <string.h>

int main(int argc, char** argv) {
  char path[1024], err[256];
  semsafe_cell_t* cell = NULL;
  semsafe_filter_t* filter = NULL;
  semsafe_nominal_t nominal;
  double q[12] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0, 0.0, -1.6, 1.6, -1.6, -1.6, 0.0}, qd[12] = {0}, u[12];
  semsafe_status_t st;
  if (semsafe_abi_version() != SEMSAFE_ABI_VERSION || semsafe_version() != SEMSAFE_VERSION_NUMBER) {
    printf("version mismatch: header %d (ABI %d), library %u (ABI %u)\n", SEMSAFE_VERSION_NUMBER, SEMSAFE_ABI_VERSION,
           (unsigned)semsafe_version(), (unsigned)semsafe_abi_version());
    return 1;
  }
  if (strncmp(semsafe_status_string(SEMSAFE_ERR_PARSE), "SEMSAFE_ERR_PARSE", 17) != 0) return 2;
  printf("semsafe %s (ABI %u)", semsafe_version_string(), (unsigned)semsafe_abi_version());
  if (argc > 1) {
    snprintf(path, sizeof path, "%s/cells/dual_ur.json", argv[1]);
    st = semsafe_cell_load_file(path, &cell, err, sizeof err);
    if (st == SEMSAFE_OK) st = semsafe_filter_create(cell, SEMSAFE_LEVEL_VELOCITY, NULL, NULL, &filter, err, sizeof err);
    semsafe_nominal_default(&nominal);
    if (st == SEMSAFE_OK) st = semsafe_filter_step(filter, q, qd, 12, &nominal, u, 12);
    if (st != SEMSAFE_OK) {
      printf("\n%s: %s %s\n", semsafe_status_string(st), err, filter ? semsafe_filter_last_error(filter) : "");
      return 3;
    }
    printf(", one filter step on the installed dual_ur cell");
    semsafe_filter_destroy(filter);
    semsafe_cell_destroy(cell);
  }
  printf("\n");
  return 0;
}
