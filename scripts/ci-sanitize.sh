#!/usr/bin/env bash
# CI: the whole test suite (no benchmarks) under AddressSanitizer + UndefinedBehaviorSanitizer.
#
# GCC, RelWithDebInfo (-O2 -g: ASan at -O0 makes the closed-loop tests several times slower),
# -fno-sanitize-recover=undefined (every UBSan report fails its test), the shared library
# instrumented too. The build goes to ${SEMSAFE_ASAN_BUILD_DIR:-build-asan}; extra arguments go to
# ctest. Time-boxed: the build and the ctest run each get a `timeout` (SEMSAFE_ASAN_BUILD_TIMEOUT,
# SEMSAFE_ASAN_TEST_TIMEOUT, seconds); running out is a failure, not a silent pass.
#
# Scope (SEMSAFE_ASAN_SCOPE):
#   full (default)  every component and every test folder
#   core (CI)       the product core and its C ABI: tests/{model,dynamics,geometry,qp,sim,semantics,
#                   filter,capi} with the rtde/dds/perception/vla components off. CI runs this one
#                   so that the job stays time-boxed on 2 cores (the full scope builds every
#                   component a second time with instrumentation, ≈ 1 h there); run the full scope
#                   by hand before a release: `bash scripts/ci-sanitize.sh`.
#
# Excluded tests, each with its reason (kept short; everything else runs):
#   *_smoke (bench-smoke)     benchmarks are not built in this configuration
#   *_tsan                    ThreadSanitizer tests: TSan cannot be combined with ASan
#   python_*, rust_binding    load libsemsafe.so into an uninstrumented interpreter / cargo test
#                             binary, so they cannot run as plain ctest entries here; the
#                             bindings stage below runs them with the sanitizer runtimes preloaded
#                             (full scope; SEMSAFE_ASAN_BINDINGS=0/1 overrides)
#   capi_abi                  compares the DWARF of the -g probe library: sanitizer instrumentation
#                             is not the shipped ABI (checked in the normal build)
#   install_*                 installs and rebuilds a consumer against the package: tests packaging,
#                             not memory safety (runs in the normal build)
# Bindings stage (after ctest): the Python binding's pytest suite and example under
# /usr/bin/python3, and the Rust binding's integration tests (cargo builds normally; cargo's test
# runner preloads the runtimes for the test binaries only), all against the instrumented
# libsemsafe.so with libasan + libubsan preloaded. Memory errors and undefined behaviour fail the
# stage; leak checking is off there (CPython and the Rust runtime keep allocations to exit by
# design), it stays on for every C/C++ test above. A missing pytest/numpy or cargo fails the stage
# (it is asked for explicitly), it is never a silent pass.
# Pace: the DDS, RTDE and conformance tests run a 500 Hz loop against simulated controllers with
# their own clocks and watchdogs; an instrumented step (≈ 3 ms) is longer than the 2 ms period. In
# this build their real-time-pace expectations (mean period, deadline misses, links never dropped by
# a watchdog, task progress within the test's wall time; the conformance timing and page-fault
# thresholds) are printed as "[pace] not asserted" instead of checked (tests/support/pacing.hpp,
# tests/conformance/CMakeLists.txt); every safety invariant and every rejection is still asserted,
# and the Release suite asserts the pace on every CI run. Measured (full scope, 2026-12-18): build
# 1309 s, ctest 44 entries in 1040 s, bindings stage 60 s.
# LeakSanitizer suppressions: tests/capi/lsan.supp (libgfortran's start-up strdup, urdfdom's
# parseURDF leak of a rejected document — both inside Debian libraries).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${SEMSAFE_ASAN_BUILD_DIR:-$here/build-asan}
jobs=${SEMSAFE_JOBS:-$(nproc)}
build_timeout=${SEMSAFE_ASAN_BUILD_TIMEOUT:-1200}
test_timeout=${SEMSAFE_ASAN_TEST_TIMEOUT:-900}
start=$(date +%s)

scope=${SEMSAFE_ASAN_SCOPE:-full}
case "$scope" in
  full) scope_args=(-DSEMSAFE_TEST_ONLY=) ;;
  core) scope_args=(-DSEMSAFE_WITH_RTDE=OFF -DSEMSAFE_WITH_DDS=OFF -DSEMSAFE_WITH_PERCEPTION=OFF -DSEMSAFE_WITH_VLA=OFF
                    "-DSEMSAFE_TEST_ONLY=model;dynamics;geometry;qp;sim;semantics;filter;capi;judge") ;;
  *) echo "[sanitize] SEMSAFE_ASAN_SCOPE must be full or core, not '$scope'" >&2; exit 2 ;;
esac
echo "[sanitize] scope: $scope"

san="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DSEMSAFE_WARNINGS_AS_ERRORS=OFF -DSEMSAFE_BUILD_BENCHMARKS=OFF \
  -DCMAKE_C_COMPILER=gcc -DCMAKE_CXX_COMPILER=g++ \
  "-DCMAKE_C_FLAGS=$san" "-DCMAKE_CXX_FLAGS=$san" \
  "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=address,undefined" \
  "-DCMAKE_SHARED_LINKER_FLAGS=-fsanitize=address,undefined" \
  "${scope_args[@]}" ${SEMSAFE_ASAN_CMAKE_ARGS:-} >/dev/null
echo "[sanitize] building in $build (timeout ${build_timeout}s)"
timeout --signal=TERM --kill-after=30 "$build_timeout" cmake --build "$build" -j "$jobs" >"$build/build.log" 2>&1 || {
  rc=$?
  tail -n 60 "$build/build.log"
  [ "$rc" -eq 124 ] && echo "[sanitize] FAILED: build exceeded ${build_timeout}s" || echo "[sanitize] FAILED: build (exit $rc)"
  exit 1
}
echo "[sanitize] built in $(( $(date +%s) - start )) s"

export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export LSAN_OPTIONS="suppressions=$here/tests/capi/lsan.supp${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
exclude='_smoke$|_tsan$|^python_|^rust_binding$|^capi_abi$|^install'
cd "$build"
tstart=$(date +%s)
timeout --signal=TERM --kill-after=30 "$test_timeout" \
  ctest --output-on-failure -j "$jobs" -E "$exclude" --timeout 600 "$@" || {
  rc=$?
  [ "$rc" -eq 124 ] && echo "[sanitize] FAILED: ctest exceeded ${test_timeout}s" || echo "[sanitize] FAILED: ctest (exit $rc)"
  exit 1
}
echo "[sanitize] OK: ctest in $(( $(date +%s) - tstart )) s"

default_bindings=0
[ "$scope" = full ] && default_bindings=1
if [ "${SEMSAFE_ASAN_BINDINGS:-$default_bindings}" = 1 ]; then
  bstart=$(date +%s)
  lib="$build/libsemsafe.so"  # the product library (tests/capi/abi holds a probe of the same name)
  [ -e "$lib" ] || { echo "[sanitize] FAILED: bindings stage: no $lib"; exit 1; }
  preload="$(gcc -print-file-name=libasan.so):$(gcc -print-file-name=libubsan.so)"
  bind_asan="${ASAN_OPTIONS/detect_leaks=1/detect_leaks=0}"
  binding_fail() { echo "[sanitize] FAILED: bindings stage: $1"; exit 1; }
  echo "[sanitize] bindings: Python (pytest + example) and Rust (cargo test) on $lib, runtimes preloaded"
  ( cd "$here" && export SEMSAFE_LIBRARY="$lib" SEMSAFE_MODELS_DIR="$here/models" PYTHONDONTWRITEBYTECODE=1 &&
    ASAN_OPTIONS="$bind_asan" LD_PRELOAD="$preload" timeout 900 /usr/bin/python3 bindings/python/tests/run_tests.py ) ||
    binding_fail "python_binding (exit $?; 77 = pytest or numpy missing)"
  ( cd "$here" && export SEMSAFE_LIBRARY="$lib" SEMSAFE_MODELS_DIR="$here/models" PYTHONPATH="$here/bindings/python" PYTHONDONTWRITEBYTECODE=1 &&
    ASAN_OPTIONS="$bind_asan" LD_PRELOAD="$preload" timeout 900 /usr/bin/python3 examples/python_filter.py --steps 250 ) ||
    binding_fail "python_example (exit $?)"
  cargo=$(command -v cargo || echo "$HOME/.cargo/bin/cargo")
  [ -x "$cargo" ] || binding_fail "cargo not found"
  ( cd "$here/bindings/rust" && export SEMSAFE_LIB_DIR="$(dirname "$lib")" SEMSAFE_MODELS_DIR="$here/models" CARGO_TARGET_DIR="$build/rust-target" &&
    ASAN_OPTIONS="$bind_asan" CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_RUNNER="env LD_PRELOAD=$preload" \
      timeout 1200 "$cargo" test --offline --quiet --tests ) || binding_fail "rust_binding (exit $?)"
  echo "[sanitize] OK: bindings in $(( $(date +%s) - bstart )) s"
fi
echo "[sanitize] OK: total $(( $(date +%s) - start )) s"
