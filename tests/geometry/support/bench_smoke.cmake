# semsafe_add_benchmark() resolves support/bench_smoke.cmake against the calling directory
# (CMAKE_CURRENT_SOURCE_DIR inside the function), so benchmarks registered from tests/geometry
# look for it here. Forward to the shared script. (Remove once tests/CMakeLists.txt uses
# CMAKE_CURRENT_FUNCTION_LIST_DIR.)
include(${CMAKE_CURRENT_LIST_DIR}/../../support/bench_smoke.cmake)
