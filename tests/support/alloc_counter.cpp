#include "alloc_counter.hpp"

#include <cerrno>
#include <cstdlib>
#include <new>

// glibc's real allocator entry points.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
void __libc_free(void*);
}

namespace {
thread_local std::uint64_t t_count = 0;
thread_local bool t_armed = false;
bool g_seen_call = false;
inline void note() noexcept {
  g_seen_call = true;
  if (t_armed) ++t_count;
}
}  // namespace

extern "C" {
void* malloc(size_t n) {
  note();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  note();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  note();
  return __libc_realloc(p, n);
}
void* memalign(size_t align, size_t n) {
  note();
  return __libc_memalign(align, n);
}
void* aligned_alloc(size_t align, size_t n) {
  note();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, size_t align, size_t n) {
  note();
  void* p = __libc_memalign(align, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void free(void* p) { __libc_free(p); }
}

namespace semsafe::testing {

std::uint64_t thread_allocation_count() noexcept { return t_count; }
void arm_thread_counter(bool armed) noexcept { t_armed = armed; }

bool interposer_active() noexcept {
  // Make one real allocation with the counter armed and see it counted.
  const bool was = t_armed;
  t_armed = true;
  const std::uint64_t before = t_count;
  void* volatile p = std::malloc(16);
  std::free(p);
  const bool seen = t_count == before + 1;
  t_count = before;
  t_armed = was;
  return seen && g_seen_call;
}

AllocationScope::AllocationScope() noexcept : start_(thread_allocation_count()) {
  arm_thread_counter(true);
}
AllocationScope::~AllocationScope() { arm_thread_counter(false); }

}  // namespace semsafe::testing
