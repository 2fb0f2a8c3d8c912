// The allocation counter of tests/support/alloc_counter.hpp for AddressSanitizer builds.
//
// The normal counter interposes malloc & co., which cannot coexist with ASan's allocator (ASan owns
// malloc and operator new). Under ASan the sanitizer runtime offers allocation hooks instead:
// __sanitizer_install_malloc_and_free_hooks registers a callback that runs on the allocating
// thread for EVERY allocation of the sanitizer allocator (malloc, calloc, realloc, the aligned
// forms and operator new), so counting there sees at least what the interposer sees. Declared
// here because GCC ships no <sanitizer/allocator_interface.h>; both libasan (GCC) and
// compiler-rt (clang) export the function.
#include <cstddef>
#include <cstdlib>

#include "alloc_counter.hpp"

extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));

namespace {
thread_local std::uint64_t t_count = 0;
thread_local bool t_armed = false;
bool g_installed = false;

void on_malloc(const volatile void*, std::size_t) {
  if (t_armed) ++t_count;
}
void on_free(const volatile void*) {}

struct Installer {
  Installer() { g_installed = __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free) != 0; }
} g_installer;
}  // namespace

namespace semsafe::testing {

std::uint64_t thread_allocation_count() noexcept { return t_count; }
void arm_thread_counter(bool armed) noexcept { t_armed = armed; }

bool interposer_active() noexcept {
  const bool was = t_armed;
  t_armed = true;
  const std::uint64_t before = t_count;
  void* volatile p = std::malloc(16);
  std::free(p);
  int* volatile n = new int(3);  // operator new must be seen too
  delete n;
  const bool seen = t_count == before + 2;
  t_count = before;
  t_armed = was;
  return g_installed && seen;
}

AllocationScope::AllocationScope() noexcept : start_(thread_allocation_count()) { arm_thread_counter(true); }
AllocationScope::~AllocationScope() { arm_thread_counter(false); }

}  // namespace semsafe::testing
