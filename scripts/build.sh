#!/usr/bin/env bash
# Configure and build semsafe (Release) into ${SEMSAFE_BUILD_DIR:-build}. Used by test.sh and demo.sh.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${SEMSAFE_BUILD_DIR:-$here/build}
jobs=${SEMSAFE_JOBS:-$(nproc)}
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release ${SEMSAFE_CMAKE_ARGS:-} >/dev/null
cmake --build "$build" -j "$jobs"
