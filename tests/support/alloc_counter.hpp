#pragma once
// Heap-allocation counter for tests and benchmarks.
//
// Linking tests/support/alloc_counter.cpp into an executable interposes malloc, calloc, realloc,
// posix_memalign, aligned_alloc, memalign and free (glibc forwards operator new to malloc, and
// Eigen's aligned allocator uses malloc), so every heap allocation of any thread is counted while a
// scope is armed. Usage:
//
//   semsafe::testing::AllocationScope scope;   // starts counting on this thread
//   run_step();
//   EXPECT_EQ(scope.allocations(), 0u);
#include <cstddef>
#include <cstdint>

namespace semsafe::testing {

// Number of allocations on the calling thread since the counter was armed; counting is
// per-thread so that gtest's own bookkeeping in other threads does not interfere.
std::uint64_t thread_allocation_count() noexcept;
void arm_thread_counter(bool armed) noexcept;
// True when the interposer is linked in and active (a test that cannot see allocations would
// otherwise pass vacuously; AllocationScope checks this).
bool interposer_active() noexcept;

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
