// libFuzzer: bytes → a file → semsafe_model_load_json_file and semsafe_cell_load_file (robot and
// cell JSON). Errors must come back as statuses with a message, never a crash.
#include <cstring>

#include "fuzz_common.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = fuzz::write_file(data, size, ".json");
  char err[256];
  semsafe_model_t* m = nullptr;
  semsafe_status_t st = semsafe_model_load_json_file(path.c_str(), &m, err, sizeof err);
  fuzz::require((st == SEMSAFE_OK) == (m != nullptr), "model handle iff OK");
  fuzz::require(st == SEMSAFE_OK || std::strlen(err) > 0, "a message with every error");
  semsafe_model_destroy(m);
  semsafe_cell_t* c = nullptr;
  st = semsafe_cell_load_file(path.c_str(), &c, err, sizeof err);
  fuzz::require((st == SEMSAFE_OK) == (c != nullptr), "cell handle iff OK");
  fuzz::require(st == SEMSAFE_OK || std::strlen(err) > 0, "a message with every error");
  semsafe_cell_destroy(c);
  return 0;
}
