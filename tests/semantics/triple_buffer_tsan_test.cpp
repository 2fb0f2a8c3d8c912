// ThreadSanitizer test of TripleBuffer (the synchronisation inside SceneBuffer): a writer publishes
// far faster than 5 Hz (as fast as it can), a reader acquires concurrently and verifies every
// payload it sees is internally consistent (no torn value) and that sequence numbers never go
// backwards; after the writer stops, the reader gets exactly the last publication. Built with -fsanitize=thread; any data race makes TSan fail the run (exit code 66).
#include <atomic>
#include <cstdint>
#include <cstdio>
#include <thread>

#include "semsafe/util/triple_buffer.hpp"

namespace {
struct Payload {
  std::uint64_t sequence = 0;
  std::uint64_t data[256] = {};
  std::uint64_t checksum = 0;
};
}  // namespace

int main() {
  semsafe::semantics::TripleBuffer<Payload> buf;
  constexpr std::uint64_t kMinReads = 1000000, kMinDistinct = 200, kMaxReads = 50000000;
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> published{0};
  std::thread writer([&] {
    for (std::uint64_t s = 1; !stop.load(std::memory_order_relaxed); ++s) {
      Payload& p = buf.writer_slot();
      p.sequence = s;
      std::uint64_t sum = 0;
      for (std::uint64_t i = 0; i < 256; ++i) {
        p.data[i] = s * 2654435761u + i;
        sum += p.data[i];
      }
      p.checksum = sum;
      buf.publish();
      published.store(s, std::memory_order_relaxed);
    }
  });
  std::uint64_t reads = 0, torn = 0, backwards = 0, last = 0, distinct = 0;
  while ((reads < kMinReads || distinct < kMinDistinct) && reads < kMaxReads) {
    if (buf.acquire()) ++distinct;
    ++reads;
    if (!buf.has_value()) continue;
    const Payload& p = buf.reader_slot();
    std::uint64_t sum = 0;
    bool ok = true;
    for (std::uint64_t i = 0; i < 256; ++i) {
      ok = ok && p.data[i] == p.sequence * 2654435761u + i;
      sum += p.data[i];
    }
    if (!ok || sum != p.checksum) ++torn;
    if (p.sequence < last) ++backwards;
    last = p.sequence;
  }
  stop.store(true);
  writer.join();
  buf.acquire();
  const bool final_ok = buf.has_value() && buf.reader_slot().sequence == published.load();
  std::printf("reads %llu, publications %llu, distinct scenes seen %llu, torn %llu, backwards %llu, final %s\n",
              static_cast<unsigned long long>(reads), static_cast<unsigned long long>(published.load()),
              static_cast<unsigned long long>(distinct),
              static_cast<unsigned long long>(torn), static_cast<unsigned long long>(backwards), final_ok ? "ok" : "WRONG");
  return (torn == 0 && backwards == 0 && final_ok && distinct >= kMinDistinct) ? 0 : 1;
}
