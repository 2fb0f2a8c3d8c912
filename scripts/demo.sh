#!/usr/bin/env bash
# The main job: set up dependencies, build, load the dual-arm cell and run the demo on the
# built-in simulator.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bash "$here/scripts/setup-deps.sh"
bash "$here/scripts/build.sh"
build=${SEMSAFE_BUILD_DIR:-$here/build}
"$build/semsafe-info" "$here/models/cells/dual_ur.json"
echo
"$build/semsafe-demo" --cell "$here/models/cells/dual_ur.json" "$@"
