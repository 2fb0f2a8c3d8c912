// The allocation counter of alloc_interposer.hpp for AddressSanitizer builds.
//
// ASan owns malloc and operator new, so the interposer (alloc_interposer.cpp) cannot be linked.
// The sanitizer runtime calls a registered hook on the allocating thread for every allocation of
// its allocator (malloc, calloc, realloc, the aligned forms and operator new alike) and for every
// free, so the counts are complete; they cannot be told apart by kind, so all allocations are
// reported as `malloc` and all releases as `free`. (GCC ships no <sanitizer/allocator_interface.h>;
// both libasan and compiler-rt export the function.)
#include <cstddef>
#include <cstdlib>

#include "alloc_interposer.hpp"

extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));

namespace {
using semsafe::conformance::alloc::Counts;
__attribute__((tls_model("initial-exec"))) thread_local bool t_armed = false;
__attribute__((tls_model("initial-exec"))) thread_local Counts t_counts{};
bool g_installed = false;

void on_malloc(const volatile void*, std::size_t) {
  if (t_armed) ++t_counts.malloc;
}
void on_free(const volatile void* p) {
  if (p != nullptr && t_armed) ++t_counts.free;
}
struct Installer {
  Installer() { g_installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free) != 0; }
} g_installer;
}  // namespace

namespace semsafe::conformance::alloc {

void arm(bool on) noexcept { t_armed = on; }
Counts thread_counts() noexcept { return t_counts; }

bool active() noexcept {
  const Counts before = t_counts;
  const bool was = t_armed;
  t_armed = true;
  void* volatile p = std::malloc(24);
  std::free(p);
  int* volatile n = new int(7);  // operator new must be seen too
  delete n;
  const bool seen = t_counts.malloc == before.malloc + 2;
  t_counts = before;
  t_armed = was;
  return g_installed && seen;
}

}  // namespace semsafe::conformance::alloc
