#!/usr/bin/env bash
# The test command: set up dependencies, build (Release, warnings as errors) and run the whole suite.
# Extra arguments go to ctest (e.g. scripts/test.sh -L model).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bash "$here/scripts/setup-deps.sh"
SEMSAFE_CMAKE_ARGS="-DSEMSAFE_WARNINGS_AS_ERRORS=ON ${SEMSAFE_CMAKE_ARGS:-}" bash "$here/scripts/build.sh"
build=${SEMSAFE_BUILD_DIR:-$here/build}
cd "$build"
ctest --output-on-failure -j "${SEMSAFE_JOBS:-$(nproc)}" "$@"
