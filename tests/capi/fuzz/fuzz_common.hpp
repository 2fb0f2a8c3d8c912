#pragma once
// Shared helpers of the libFuzzer targets (C ABI): a NUL-terminated copy of the input, a scratch
// file, the dual-arm cell loaded once, and a trap when an output is not finite.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "semsafe.h"

namespace fuzz {

// A C ABI input struct followed by 4096 zero bytes — the most any struct_size makes the library
// read (above that it refuses the size unread) — so that a fuzzed struct_size stays inside the
// caller's memory, as the ABI's contract asks of every caller: value-initialise with {}.
template <class T>
struct Padded {
  T value;
  unsigned char tail[4096];
};


inline std::string text(const uint8_t* data, size_t size) { return std::string(reinterpret_cast<const char*>(data), size); }

// A per-process scratch file holding the input (the file loaders take paths).
inline const std::string& write_file(const uint8_t* data, size_t size, const char* ext) {
  static std::string path = std::string("/tmp/semsafe_fuzz_") + std::to_string(getpid()) + ext;
  if (std::FILE* f = std::fopen(path.c_str(), "wb")) {
    if (size != 0) std::fwrite(data, 1, size, f);
    std::fclose(f);
  }
  return path;
}

inline semsafe_cell_t* dual_cell() {
  static semsafe_cell_t* cell = [] {
    semsafe_cell_t* c = nullptr;
    char err[512];
    const std::string path = std::string(SEMSAFE_TEST_MODELS_DIR) + "/cells/dual_ur.json";
    if (semsafe_cell_load_file(path.c_str(), &c, err, sizeof err) != SEMSAFE_OK) {
      std::fprintf(stderr, "fuzz: cannot load %s: %s\n", path.c_str(), err);
      std::abort();
    }
    return c;
  }();
  return cell;
}

// Consumes bytes from the input.
struct Reader {
  const uint8_t* p;
  size_t n;
  template <class T>
  T get() {
    T v{};
    unsigned char* out = reinterpret_cast<unsigned char*>(&v);
    for (size_t i = 0; i < sizeof(T); ++i) out[i] = n ? (--n, *p++) : 0;
    return v;
  }
  // A double that is often "interesting": small values, limits, NaN/Inf, or raw bits.
  double real() {
    const uint8_t tag = get<uint8_t>();
    switch (tag % 8) {
      case 0: return std::nan("");
      case 1: return (tag & 8) ? INFINITY : -INFINITY;
      case 2: return get<double>();
      default: return (static_cast<double>(get<int16_t>()) / 4096.0);  // [-8, 8)
    }
  }
};

inline void require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz invariant violated: %s\n", what);
    __builtin_trap();
  }
}

}  // namespace fuzz
