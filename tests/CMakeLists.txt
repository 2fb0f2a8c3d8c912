# The test suite. Each folder mirrors src/ and adds its tests with semsafe_add_test();
# benchmarks (Google Benchmark, JSON output) live in tests/bench and are not run by ctest, except
# a short smoke run labelled "bench-smoke" that checks they start and produce valid JSON.
set(SEMSAFE_TESTS_DIR ${CMAKE_CURRENT_SOURCE_DIR})
find_package(GTest REQUIRED)
find_package(benchmark QUIET)
find_package(orocos_kdl QUIET)

# An ASan (+ UBSan) build of the tests (scripts/ci-sanitize.sh): the folders below read this one flag.
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  set(SEMSAFE_SANITIZED_TESTS ON)
else()
  set(SEMSAFE_SANITIZED_TESTS OFF)
endif()

# The allocation counter (support/alloc_counter.hpp): the one of semsafe-conformance, library
# semsafe_alloc_counter (conformance/CMakeLists.txt) — a malloc/operator-new interposer normally;
# under AddressSanitizer (the same sanitize=address test as SEMSAFE_SANITIZED_TESTS) the same
# interface counts through the sanitizer's allocation hooks, so every zero-allocation test also runs
# in the ASan build. SEMSAFE_ALLOC_COUNTER_SOURCE: its source, for executables that compile it in
# (tests/capi/capi_test, which links only the shared library).
if(NOT TARGET semsafe_alloc_counter)
  message(FATAL_ERROR "tests: semsafe_alloc_counter (conformance/CMakeLists.txt) is needed by the allocation tests")
endif()
get_target_property(SEMSAFE_ALLOC_COUNTER_SOURCE semsafe_alloc_counter SOURCES)
add_library(semsafe_test_support STATIC support/paths.cpp)
target_link_libraries(semsafe_test_support PUBLIC semsafe_alloc_counter)
if(SEMSAFE_SANITIZED_TESTS)
  # statistical tests (hundreds of closed-loop episodes) run a tenth of their episodes under the
  # sanitizers, which check memory and UB, not statistics (ASan+UBSan run them ~15× slower);
  # real-time-pace expectations are reported, not asserted (support/pacing.hpp)
  target_compile_definitions(semsafe_test_support PUBLIC SEMSAFE_SANITIZER_BUILD=1)
endif()
target_include_directories(semsafe_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/support)
# the paths only in paths.cpp (model_path(), data_path()): the other objects' command lines
# stay the same across checkouts
set_source_files_properties(support/paths.cpp PROPERTIES COMPILE_DEFINITIONS
  "SEMSAFE_TEST_MODELS_DIR=\"${PROJECT_SOURCE_DIR}/models\";SEMSAFE_TEST_DATA_DIR=\"${CMAKE_CURRENT_SOURCE_DIR}/data\"")
target_link_libraries(semsafe_test_support PUBLIC semsafe::core)

# semsafe_add_test(<name> SOURCES <files...> [LIBS <targets...>] [LABELS <labels...>])
function(semsafe_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE semsafe_test_support semsafe::core GTest::gtest GTest::gtest_main ${T_LIBS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(${name} PRIVATE ${SEMSAFE_WARNING_FLAGS})
  add_test(NAME ${name} COMMAND ${name} --gtest_brief=1)
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" TIMEOUT 600)
endfunction()

# semsafe_add_benchmark(<name> SOURCES <files...> [LIBS <targets...>])
function(semsafe_add_benchmark name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  if(NOT SEMSAFE_BUILD_BENCHMARKS OR NOT benchmark_FOUND)
    return()
  endif()
  add_executable(${name} ${B_SOURCES})
  target_link_libraries(${name} PRIVATE semsafe_test_support semsafe::core benchmark::benchmark ${B_LIBS})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_options(${name} PRIVATE ${SEMSAFE_WARNING_FLAGS})
  # Smoke run: every benchmark once, JSON out, checked for validity by the test itself.
  add_test(NAME ${name}_smoke COMMAND ${CMAKE_COMMAND}
    -DBENCH=$<TARGET_FILE:${name}> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/${name}_smoke.json
    -P ${SEMSAFE_TESTS_DIR}/support/bench_smoke.cmake)
  set_tests_properties(${name}_smoke PROPERTIES LABELS "bench-smoke" TIMEOUT 600)
endfunction()

# Every mirrored folder with a CMakeLists.txt joins the suite (or only those named in
# SEMSAFE_TEST_ONLY, a ;-list such as "model;dynamics", for quick partial builds).
set(SEMSAFE_TEST_ONLY "" CACHE STRING "Only build these test folders (empty = all)")
file(GLOB _test_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(d IN LISTS _test_dirs)
  get_filename_component(_name ${d} NAME)
  if(SEMSAFE_TEST_ONLY AND NOT _name IN_LIST SEMSAFE_TEST_ONLY)
    continue()
  endif()
  if(IS_DIRECTORY ${d} AND EXISTS ${d}/CMakeLists.txt)
    add_subdirectory(${d})
  endif()
endforeach()

# The core's layering (cmake/modules.cmake): every #include of the core modules, and src/README.md's
# table, against the table; needs no build.
add_test(NAME layering COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
  -P ${PROJECT_SOURCE_DIR}/cmake/check_layering.cmake)
set_tests_properties(layering PROPERTIES LABELS "layering" TIMEOUT 60)

# The main job's demo, short: every filtered run must keep every constraint (exit status 0).
add_test(NAME demo_smoke COMMAND semsafe-demo --cell ${PROJECT_SOURCE_DIR}/models/cells/dual_ur.json --seconds 2)
set_tests_properties(demo_smoke PROPERTIES LABELS "demo" TIMEOUT 300 PASS_REGULAR_EXPRESSION "OK: every filtered run")
