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
#                             binary: the ASan runtime would have to be LD_PRELOADed and then
#                             reports CPython's and Rust's own deliberate leaks; they run in the
#                             normal (scripts/test.sh) build
#   capi_abi                  compares the DWARF of the -g probe library: sanitizer instrumentation
#                             is not the shipped ABI (checked in the normal build)
#   install_*                 installs and rebuilds a consumer against the package: tests packaging,
#                             not memory safety (runs in the normal build)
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
                    "-DSEMSAFE_TEST_ONLY=model;dynamics;geometry;qp;sim;semantics;filter;capi") ;;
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
echo "[sanitize] OK: ctest in $(( $(date +%s) - tstart )) s, total $(( $(date +%s) - start )) s"
