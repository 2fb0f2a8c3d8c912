#!/usr/bin/env bash
# CI: builds the libFuzzer targets of the C ABI (tests/capi/fuzz) with clang-14
# (-fsanitize=fuzzer,address,undefined) and runs each for a bounded time on its committed seed
# corpus (tests/capi/fuzz/corpus/<target>/, every seed replayed first). Any crash, sanitizer report,
# leak, timeout or broken invariant fails the script; the reproducer (crash-*/leak-*/timeout-*) is
# left in the build tree and printed — add it to the target's corpus as a regression seed once fixed.
#
#   SEMSAFE_FUZZ_SECONDS   seconds per target (default 45; 5 targets → ≈ 4 min)
#   SEMSAFE_FUZZ_BUILD_DIR build directory (default build-fuzz)
#   SEMSAFE_FUZZ_BUILD_TIMEOUT  seconds for the build (default 1200)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${SEMSAFE_FUZZ_BUILD_DIR:-$here/build-fuzz}
seconds=${SEMSAFE_FUZZ_SECONDS:-45}
jobs=${SEMSAFE_JOBS:-$(nproc)}
build_timeout=${SEMSAFE_FUZZ_BUILD_TIMEOUT:-1200}
targets="urdf json settings step scene"
start=$(date +%s)

for tool in clang-14 clang++-14; do
  command -v "$tool" >/dev/null || { echo "[fuzz] FAILED: $tool not found (Debian: clang-14, libclang-rt-14-dev)"; exit 1; }
done
CC=clang-14 CXX=clang++-14 cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DSEMSAFE_FUZZ=ON -DSEMSAFE_TEST_ONLY=capi -DSEMSAFE_BUILD_BENCHMARKS=OFF \
  -DSEMSAFE_FUZZ_SECONDS="$seconds" \
  "-DCMAKE_CXX_FLAGS=-fsanitize=address,undefined,fuzzer-no-link -fno-omit-frame-pointer" >/dev/null
echo "[fuzz] building $targets in $build"
timeout --kill-after=30 "$build_timeout" cmake --build "$build" -j "$jobs" --target semsafe_fuzzers >"$build/build.log" 2>&1 || {
  tail -n 60 "$build/build.log"
  echo "[fuzz] FAILED: build"
  exit 1
}
echo "[fuzz] built in $(( $(date +%s) - start )) s; ${seconds} s per target"

export LSAN_OPTIONS="suppressions=$here/tests/capi/fuzz/lsan.supp"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
failed=""
for t in $targets; do
  work="$build/fuzz_corpus/$t"
  art="$build/fuzz_artifacts/$t"
  mkdir -p "$work" "$art"
  log="$build/fuzz_$t.log"
  # -max_total_time bounds the run; timeout(1) is the outer guard (libFuzzer stops on its own).
  if timeout --kill-after=30 $(( seconds + 120 )) "$build/tests/capi/fuzz_$t" -max_total_time="$seconds" -timeout=20 \
      -rss_limit_mb=4096 -print_final_stats=1 -artifact_prefix="$art/" "$work" "$here/tests/capi/fuzz/corpus/$t" >"$log" 2>&1; then
    echo "[fuzz] $t OK: $(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}') runs, corpus $(ls "$work" | wc -l) new inputs"
  else
    echo "[fuzz] $t FAILED:"
    grep -E 'ERROR|SUMMARY|invariant|Test unit written|runtime error' "$log" | head -20 || true
    tail -n 30 "$log"
    failed="$failed $t"
  fi
done
if [ -n "$failed" ]; then
  echo "[fuzz] FAILED:$failed (reproducers in $build/fuzz_artifacts/)"
  exit 1
fi
echo "[fuzz] OK: every target ran ${seconds} s without a finding; total $(( $(date +%s) - start )) s"
