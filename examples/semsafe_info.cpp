#include <cstdio>

#include "semsafe/version.hpp"

int main() {
  std::printf("semsafe %s\n", SEMSAFE_VERSION_STRING);
  return 0;
}
