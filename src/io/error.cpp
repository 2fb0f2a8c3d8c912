// Anchor translation unit for include/semsafe/error.hpp (header-only today).
#include "semsafe/error.hpp"
