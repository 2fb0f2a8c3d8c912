#pragma once
// The allocation counter of the tests and of semsafe-conformance (library semsafe_alloc_counter,
// conformance/CMakeLists.txt; one implementation, two variants):
//   * alloc_counter.cpp: an interposer. The executable's malloc, calloc, realloc, free,
//     memalign / aligned_alloc / posix_memalign and every operator new / delete are replaced by
//     counting wrappers around glibc's __libc_* entry points. Calls from shared libraries resolve
//     to these definitions too (libsemsafe.so's among them), so what the C ABI allocates is seen.
//   * alloc_counter_sanitizer.cpp: under AddressSanitizer (which owns malloc and operator new) the
//     sanitizer's allocation hooks count instead; they see every allocation and free of its
//     allocator but not which function made it, so allocations count as `malloc`, releases as `free`.
// A call is counted only on a thread whose thread-local flag is armed (a test around the code
// under test, the conformance control thread around each filter step), so other threads (gtest's,
// the semantic side, stressors) do not interfere. Link it into executables only (initial-exec TLS).
// Everything here is noexcept, async-signal-safe and allocation-free.
//
//   semsafe::testing::AllocationScope scope;   // arms counting on this thread
//   run_step();
//   EXPECT_EQ(scope.allocations(), 0u);
#include <cstdint>

namespace semsafe::testing {

// The calling thread's armed calls, by kind.
struct AllocationCounts {
  std::uint64_t malloc = 0, calloc = 0, realloc = 0, aligned = 0, free = 0;
  std::uint64_t op_new = 0, op_delete = 0;
  // Allocation calls (anything that may take memory from the heap). Releases are reported apart.
  std::uint64_t allocations() const noexcept { return malloc + calloc + realloc + aligned + op_new; }
  std::uint64_t releases() const noexcept { return free + op_delete; }
};

// The calling thread's counts since it started (armed calls only).
AllocationCounts thread_allocation_counts() noexcept;
// thread_allocation_counts().allocations().
std::uint64_t thread_allocation_count() noexcept;
// Arms / disarms counting on the calling thread.
void arm_thread_counter(bool armed) noexcept;
// True when the counter is linked in and sees this thread's calls (checked with one armed malloc
// and one armed operator new and their releases): a test that cannot see allocations would
// otherwise pass vacuously.
bool interposer_active() noexcept;

// Arms counting on this thread for its lifetime; allocations() since construction.
class AllocationScope {
 public:
  AllocationScope() noexcept;
  ~AllocationScope();
  AllocationScope(const AllocationScope&) = delete;
  AllocationScope& operator=(const AllocationScope&) = delete;
  std::uint64_t allocations() const noexcept { return thread_allocation_count() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace semsafe::testing
