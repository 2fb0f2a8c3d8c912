#pragma once
// semsafe::semantics::TripleBuffer — wait-free single-writer / single-reader hand-over of a value
// that is too large to copy every cycle (the compiled scene). Header-only so that the exact same
// synchronisation code is exercised by the ThreadSanitizer test (tests/semantics).
//
// Three slots. The writer owns `back`, the reader owns `front`, and `middle` is shared through one
// atomic word (slot index | kFresh). Publishing = one atomic exchange of back with middle (tagged
// fresh); acquiring = if the fresh bit is set, one atomic exchange of front with middle. Neither
// side ever waits for the other, loops, or touches a slot the other side owns, so a reader can
// never observe a half-written value. The exchanges are acq_rel: the writer's writes to a slot
// happen-before the reader's reads after the exchange that hands it that slot.
//
// Thread-safety: exactly one writer thread (writer_slot, publish) and one reader thread (acquire,
// reader_slot, has_value) at a time. Allocation: none after construction (the slots are members).
#include <array>
#include <atomic>
#include <cstdint>

namespace semsafe::semantics {

template <class T>
class TripleBuffer {
 public:
  TripleBuffer() = default;
  // All three slots copy-constructed from `init` (use it to preallocate capacities).
  explicit TripleBuffer(const T& init) : slots_{init, init, init} {}
  TripleBuffer(const TripleBuffer&) = delete;
  TripleBuffer& operator=(const TripleBuffer&) = delete;

  // --- writer ---
  // The slot the writer may fill; it is not visible to the reader until publish().
  T& writer_slot() noexcept { return slots_[back_]; }
  // Makes the writer slot the latest value; the writer gets a new (older, unused) slot.
  void publish() noexcept {
    const std::uint32_t prev = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel);
    back_ = prev & kIndexMask;
  }

  // --- reader ---
  // Takes the latest published value if there is a newer one than the reader holds. Returns true
  // when the reader slot changed. Wait-free: one load and at most one exchange.
  bool acquire() noexcept {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0u) return false;
    const std::uint32_t prev = middle_.exchange(front_, std::memory_order_acq_rel);
    front_ = prev & kIndexMask;
    has_value_ = true;
    return true;
  }
  // The value the reader holds (meaningful once has_value()).
  const T& reader_slot() const noexcept { return slots_[front_]; }
  bool has_value() const noexcept { return has_value_; }

 private:
  static constexpr std::uint32_t kFresh = 4u;
  static constexpr std::uint32_t kIndexMask = 3u;
  std::array<T, 3> slots_{};
  alignas(64) std::atomic<std::uint32_t> middle_{0};
  alignas(64) std::uint32_t back_ = 1;  // writer-owned
  alignas(64) std::uint32_t front_ = 2; // reader-owned
  bool has_value_ = false;              // reader-owned
};

}  // namespace semsafe::semantics
