// The allocation counter of alloc_counter.hpp: the interposer (normal builds).
#include "alloc_counter.hpp"

#include <cerrno>
#include <cstddef>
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
using semsafe::testing::AllocationCounts;
// initial-exec TLS: an access never allocates (the executable's TLS block is static).
__attribute__((tls_model("initial-exec"))) thread_local bool t_armed = false;
__attribute__((tls_model("initial-exec"))) thread_local AllocationCounts t_counts{};

inline void* checked_new(std::size_t n) {
  if (t_armed) ++t_counts.op_new;
  void* p = __libc_malloc(n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
inline void* checked_new_aligned(std::size_t n, std::align_val_t al) {
  if (t_armed) ++t_counts.op_new;
  void* p = __libc_memalign(static_cast<std::size_t>(al), n ? n : 1);
  if (!p) throw std::bad_alloc();
  return p;
}
inline void* nothrow_new(std::size_t n) noexcept {
  if (t_armed) ++t_counts.op_new;
  return __libc_malloc(n ? n : 1);
}
inline void* nothrow_new_aligned(std::size_t n, std::align_val_t al) noexcept {
  if (t_armed) ++t_counts.op_new;
  return __libc_memalign(static_cast<std::size_t>(al), n ? n : 1);
}
inline void counted_delete(void* p) noexcept {
  if (p && t_armed) ++t_counts.op_delete;
  __libc_free(p);
}
}  // namespace

extern "C" {
void* malloc(size_t n) {
  if (t_armed) ++t_counts.malloc;
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  if (t_armed) ++t_counts.calloc;
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  if (t_armed) ++t_counts.realloc;
  return __libc_realloc(p, n);
}
void* memalign(size_t align, size_t n) {
  if (t_armed) ++t_counts.aligned;
  return __libc_memalign(align, n);
}
void* aligned_alloc(size_t align, size_t n) {
  if (t_armed) ++t_counts.aligned;
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, size_t align, size_t n) {
  if (t_armed) ++t_counts.aligned;
  void* p = __libc_memalign(align, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void free(void* p) {
  if (p && t_armed) ++t_counts.free;
  __libc_free(p);
}
}

void* operator new(std::size_t n) { return checked_new(n); }
void* operator new[](std::size_t n) { return checked_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return nothrow_new(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return nothrow_new(n); }
void* operator new(std::size_t n, std::align_val_t al) { return checked_new_aligned(n, al); }
void* operator new[](std::size_t n, std::align_val_t al) { return checked_new_aligned(n, al); }
void* operator new(std::size_t n, std::align_val_t al, const std::nothrow_t&) noexcept { return nothrow_new_aligned(n, al); }
void* operator new[](std::size_t n, std::align_val_t al, const std::nothrow_t&) noexcept { return nothrow_new_aligned(n, al); }
void operator delete(void* p) noexcept { counted_delete(p); }
void operator delete[](void* p) noexcept { counted_delete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete(void* p, std::size_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_delete(p); }
void operator delete(void* p, std::align_val_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::align_val_t) noexcept { counted_delete(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { counted_delete(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { counted_delete(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { counted_delete(p); }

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
  void* q = ::operator new(24);  // a call of the function, not a new-expression: never elided
  ::operator delete(q);
  const bool seen = t_counts.malloc == before.malloc + 1 && t_counts.free == before.free + 1 && t_counts.op_new == before.op_new + 1 &&
                    t_counts.op_delete == before.op_delete + 1;
  t_counts = before;
  t_armed = was;
  return seen;
}

AllocationScope::AllocationScope() noexcept : start_(thread_allocation_count()) { arm_thread_counter(true); }
AllocationScope::~AllocationScope() { arm_thread_counter(false); }

}  // namespace semsafe::testing
