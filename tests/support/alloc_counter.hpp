#pragma once
// The tests' include name for the allocation counter. The one implementation (an interposer, or the
// sanitizer's allocation hooks under ASan) is conformance/alloc_counter.{hpp,cpp} and
// alloc_counter_sanitizer.cpp, library semsafe_alloc_counter, shared with semsafe-conformance.
#include "../../conformance/alloc_counter.hpp"
