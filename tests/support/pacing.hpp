// Checks that hold only when the code runs at its real-time pace.
//
// The DDS and RTDE tests run the control node at 500 Hz against simulated controllers that keep
// their own 500 Hz clocks and watchdogs. Some of their expectations are about that pace (mean
// period within 2 %, deadline misses under 1 %, an RTDE link never dropped by a watchdog, enough
// fresh cycles for the task to get somewhere in the time the test gives it). Under the
// sanitizers (ASan + UBSan at -O2, SEMSAFE_SANITIZER_BUILD) a filter step takes 1–3 ms, longer than
// the 2 ms period, so those expectations cannot hold, while everything the sanitizers check —
// memory, undefined behaviour — and the safety invariants (zero Sem-CBF violations, the other arm
// at rest after a link drop, malformed input rejected and counted) still can.
//
// SEMSAFE_EXPECT_PACED(assertion) runs a gtest assertion in every normal build; in a sanitizer
// build it prints the assertion as not checked, with its place, so the log shows what the
// sanitizer job did not assert (the Release suite asserts it on every CI run).
#pragma once

#include <cstdio>

namespace semsafe::testing {

#if defined(SEMSAFE_SANITIZER_BUILD)
inline constexpr bool kAtRealTimePace = false;
#else
inline constexpr bool kAtRealTimePace = true;
#endif

inline void note_unpaced(const char* assertion, const char* file, int line) {
  std::printf("[pace] not asserted in a sanitizer build (the step is slower than the period): %s at %s:%d\n", assertion, file, line);
}

}  // namespace semsafe::testing

#define SEMSAFE_EXPECT_PACED(assertion)                                   \
  do {                                                                    \
    if (::semsafe::testing::kAtRealTimePace) {                            \
      assertion;                                                          \
    } else {                                                              \
      ::semsafe::testing::note_unpaced(#assertion, __FILE__, __LINE__);   \
    }                                                                     \
  } while (0)
