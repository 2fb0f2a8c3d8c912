// The allocation counter of alloc_counter.hpp for AddressSanitizer builds.
//
// ASan owns malloc and operator new, so the interposer (alloc_counter.cpp) cannot be linked. The
// sanitizer runtime calls a registered hook on the allocating thread for every allocation of its
// allocator (malloc, calloc, realloc, the aligned forms and operator new alike) and for every free,
// so the counts are complete — at least what the interposer sees; they cannot be told apart by
// kind, so all allocations are reported as `malloc` and all releases as `free`. Declared here
// because GCC ships no <sanitizer/allocator_interface.h>; both libasan (GCC) and compiler-rt
// (clang) export the function.
#include <cstddef>
#include <cstdlib>
#include <new>

#include "alloc_counter.hpp"

extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));

namespace {
using semsafe::testing::AllocationCounts;
__attribute__((tls_model("initial-exec"))) thread_local bool t_armed = false;
__attribute__((tls_model("initial-exec"))) thread_local AllocationCounts t_counts{};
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

namespace semsafe::testing {

AllocationCounts thread_allocation_counts() noexcept { return t_counts; }
std::uint64_t thread_allocation_count() noexcept { return t_counts.allocations(); }
void arm_thread_counter(bool armed) noexcept { t_armed = armed; }

bool interposer_active() noexcept {
  const AllocationCounts before = t_counts;
  const bool was = t_armed;
  t_armed = true;
  void* volatile p = std::malloc(24);
  std::free(p);
  void* q = ::operator new(24);  // operator new must be seen too
  ::operator delete(q);
  const bool seen = t_counts.malloc == before.malloc + 2 && t_counts.free == before.free + 2;
  t_counts = before;
  t_armed = was;
  return g_installed && seen;
}

AllocationScope::AllocationScope() noexcept : start_(thread_allocation_count()) { arm_thread_counter(true); }
AllocationScope::~AllocationScope() { arm_thread_counter(false); }

}  // namespace semsafe::testing
