#pragma once
#include <string>

namespace semsafe::testing {
// Absolute path of a file under the repository's models/ folder.
std::string model_path(const std::string& relative);
// Absolute path of a file under tests/data/.
std::string data_path(const std::string& relative);
}  // namespace semsafe::testing
