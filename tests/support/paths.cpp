#include "paths.hpp"

namespace semsafe::testing {
std::string model_path(const std::string& relative) { return std::string(SEMSAFE_TEST_MODELS_DIR) + "/" + relative; }
std::string data_path(const std::string& relative) { return std::string(SEMSAFE_TEST_DATA_DIR) + "/" + relative; }
}  // namespace semsafe::testing
