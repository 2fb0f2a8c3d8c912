# Tests of the C ABI (capi/semsafe.h) through the shared library libsemsafe.so, not the core:
#   capi_c_test        C99 program: the header's bad-input table, torque closed loop (filter + sim)
#   capi_test          gtest: zero allocations through the ABI, struct_size versioning, velocity loop, ...
#   capi_exports       nm -D: only semsafe_* symbols exported, and every SEMSAFE_API function of the header
#   capi_abi           abidiff against the baseline capi/semsafe.abi (fails on an incompatible change)
#   python_binding     pytest of bindings/python against this build's library (skipped without pytest)
set(_models ${PROJECT_SOURCE_DIR}/models)

add_executable(capi_c_test capi_c_test.c)
set_target_properties(capi_c_test PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(capi_c_test PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(capi_c_test PRIVATE SEMSAFE_TEST_MODELS_DIR="${_models}")
target_link_libraries(capi_c_test PRIVATE semsafe m)
add_test(NAME capi_c_test COMMAND capi_c_test)
set_tests_properties(capi_c_test PROPERTIES LABELS "capi" TIMEOUT 600)

# The malloc interposer is linked into the executable so that it also counts what libsemsafe.so
# allocates (its malloc calls resolve to the executable's definitions).
# Under AddressSanitizer the sanitizer-hook counter is used instead (tests/CMakeLists.txt).
add_executable(capi_test capi_test.cpp ${SEMSAFE_ALLOC_COUNTER_SOURCE})
target_include_directories(capi_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
target_compile_options(capi_test PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(capi_test PRIVATE SEMSAFE_TEST_MODELS_DIR="${_models}")
target_link_libraries(capi_test PRIVATE semsafe GTest::gtest GTest::gtest_main)
add_test(NAME capi_test COMMAND capi_test --gtest_brief=1)
set_tests_properties(capi_test PROPERTIES LABELS "capi" TIMEOUT 600)
# sanitizer builds: known leaks of external libraries (tests/capi/lsan.supp); ignored otherwise
set_tests_properties(capi_test capi_c_test PROPERTIES ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan.supp")

add_test(NAME capi_exports COMMAND ${CMAKE_COMMAND} -DLIB=$<TARGET_FILE:semsafe>
  -DHEADER=${PROJECT_SOURCE_DIR}/capi/semsafe.h -P ${CMAKE_CURRENT_SOURCE_DIR}/check_exports.cmake)
set_tests_properties(capi_exports PROPERTIES LABELS "capi")

# ABI check. The shipped library is built without debug information, which abigail needs for
# types; semsafe_abi_probe is the same translation unit (capi/*.cpp, same flags, same core, same
# SONAME) built with -g, so its ABI is the shipped one.
find_program(ABIDW abidw)
find_program(ABIDIFF abidiff)
if(ABIDW AND ABIDIFF)
  add_library(semsafe_abi_probe SHARED ${SEMSAFE_CAPI_SOURCES})
  target_include_directories(semsafe_abi_probe PRIVATE ${PROJECT_SOURCE_DIR}/capi)
  target_link_libraries(semsafe_abi_probe PRIVATE semsafe_core)
  target_link_options(semsafe_abi_probe PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined)
  target_compile_options(semsafe_abi_probe PRIVATE ${SEMSAFE_WARNING_FLAGS} -g)
  target_compile_definitions(semsafe_abi_probe PRIVATE SEMSAFE_BUILDING_LIBRARY)
  set_target_properties(semsafe_abi_probe PROPERTIES OUTPUT_NAME semsafe
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/abi
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
  set(_abi_args -DABIDW=${ABIDW} -DABIDIFF=${ABIDIFF} -DLIB=$<TARGET_FILE:semsafe_abi_probe>
    -DHEADERS=${PROJECT_SOURCE_DIR}/capi -DBASELINE=${PROJECT_SOURCE_DIR}/capi/semsafe.abi
    -DCURRENT=${CMAKE_CURRENT_BINARY_DIR}/semsafe.current.abi)
  add_test(NAME capi_abi COMMAND ${CMAKE_COMMAND} ${_abi_args} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_abi.cmake)
  set_tests_properties(capi_abi PROPERTIES LABELS "capi")
  # Deliberate baseline update (after an intended, reviewed ABI change): see capi/README.md.
  add_custom_target(semsafe_update_abi_baseline
    COMMAND ${CMAKE_COMMAND} ${_abi_args} -DUPDATE=ON -P ${CMAKE_CURRENT_SOURCE_DIR}/check_abi.cmake
    DEPENDS semsafe_abi_probe VERBATIM)
else()
  message(STATUS "abidw/abidiff not found (Debian: abigail-tools): capi_abi test not added")
endif()

# Python binding tests: Debian's /usr/bin/python3 (numpy, pytest from Debian packages), not the
# first python3 on PATH; exit code 77 (pytest missing) shows as skipped.
set(SEMSAFE_PYTHON /usr/bin/python3 CACHE FILEPATH "Python interpreter for the binding tests")
if(EXISTS ${SEMSAFE_PYTHON})
  add_test(NAME python_binding COMMAND ${SEMSAFE_PYTHON} ${PROJECT_SOURCE_DIR}/bindings/python/tests/run_tests.py)
  set_tests_properties(python_binding PROPERTIES LABELS "capi;python" SKIP_RETURN_CODE 77 TIMEOUT 600
    ENVIRONMENT "SEMSAFE_LIBRARY=$<TARGET_FILE:semsafe>;SEMSAFE_MODELS_DIR=${_models};PYTHONDONTWRITEBYTECODE=1")
  add_test(NAME python_example COMMAND ${SEMSAFE_PYTHON} ${PROJECT_SOURCE_DIR}/examples/python_filter.py --steps 250)
  set_tests_properties(python_example PROPERTIES LABELS "capi;python;examples" SKIP_RETURN_CODE 77 TIMEOUT 600
    ENVIRONMENT "SEMSAFE_LIBRARY=$<TARGET_FILE:semsafe>;SEMSAFE_MODELS_DIR=${_models};PYTHONPATH=${PROJECT_SOURCE_DIR}/bindings/python;PYTHONDONTWRITEBYTECODE=1")
endif()

# The C example, built against the build tree's library (the install test builds it again
# against the installed package).
add_executable(c_filter_loop ${PROJECT_SOURCE_DIR}/examples/c_filter_loop.c)
set_target_properties(c_filter_loop PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(c_filter_loop PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_link_libraries(c_filter_loop PRIVATE semsafe m)
add_test(NAME example_c_filter_loop COMMAND c_filter_loop ${_models}/cells/dual_ur.json 1500)
set_tests_properties(example_c_filter_loop PROPERTIES LABELS "capi;examples" TIMEOUT 600)

if(EXISTS ${SEMSAFE_PYTHON})
  add_test(NAME python_pip_install COMMAND ${CMAKE_COMMAND} -DPYTHON=${SEMSAFE_PYTHON}
    -DSRC=${PROJECT_SOURCE_DIR}/bindings/python -DWORK=${CMAKE_CURRENT_BINARY_DIR}/pip-install
    -DLIB=$<TARGET_FILE:semsafe> -P ${PROJECT_SOURCE_DIR}/bindings/python/tests/pip_install_test.cmake)
  set_tests_properties(python_pip_install PROPERTIES LABELS "capi;python" TIMEOUT 300 SKIP_REGULAR_EXPRESSION "SEMSAFE_SKIP")
endif()

# libFuzzer targets over the C ABI (clang only). They compile capi/*.cpp into the fuzzer with the
# static core instead of linking libsemsafe.so, so that a sanitizer build needs no sanitizer runtime
# in a shared library. Configure a separate build (see capi/README.md "Fuzzing"):
#   CC=clang-14 CXX=clang++-14 cmake -B build-fuzz -DSEMSAFE_FUZZ=ON "-DSEMSAFE_TEST_ONLY=capi" \
#     -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined,fuzzer-no-link -fno-omit-frame-pointer"
#   cmake --build build-fuzz --target semsafe_fuzzers && ctest --test-dir build-fuzz -L fuzz
# Each ctest runs one target for SEMSAFE_FUZZ_SECONDS on the committed seed corpus (fuzz/corpus/);
# new inputs go to the build tree. A crash becomes a regression test by adding its input to
# fuzz/corpus/<target>/ (every seed is replayed on each run).
option(SEMSAFE_FUZZ "Build the libFuzzer targets of the C ABI (clang)" OFF)
set(SEMSAFE_FUZZ_SECONDS 30 CACHE STRING "Seconds per fuzz target in ctest")
if(SEMSAFE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SEMSAFE_FUZZ needs clang (libFuzzer), e.g. CXX=clang++-14")
  endif()
  add_custom_target(semsafe_fuzzers)
  foreach(t urdf json settings step scene)
    add_executable(fuzz_${t} fuzz/fuzz_${t}.cpp ${SEMSAFE_CAPI_SOURCES})
    target_include_directories(fuzz_${t} PRIVATE ${PROJECT_SOURCE_DIR}/capi)
    target_link_libraries(fuzz_${t} PRIVATE semsafe_core)
    target_compile_definitions(fuzz_${t} PRIVATE SEMSAFE_TEST_MODELS_DIR="${_models}")
    target_compile_options(fuzz_${t} PRIVATE -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
    add_dependencies(semsafe_fuzzers fuzz_${t})
    file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus/${t})
    add_test(NAME fuzz_${t} COMMAND fuzz_${t} -max_total_time=${SEMSAFE_FUZZ_SECONDS} -timeout=20 -rss_limit_mb=4096
      -print_final_stats=1 ${CMAKE_CURRENT_BINARY_DIR}/fuzz_corpus/${t} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${t})
    set_tests_properties(fuzz_${t} PROPERTIES LABELS "fuzz" TIMEOUT 900
      ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/fuzz/lsan.supp;UBSAN_OPTIONS=print_stacktrace=1")
  endforeach()
endif()

# Rust binding: `cargo test --offline` (no crates from the network) against this build's library.
find_program(CARGO cargo HINTS $ENV{HOME}/.cargo/bin)
if(CARGO)
  add_test(NAME rust_binding COMMAND ${CMAKE_COMMAND} -E env SEMSAFE_LIB_DIR=$<TARGET_FILE_DIR:semsafe>
    SEMSAFE_MODELS_DIR=${_models} CARGO_TARGET_DIR=${CMAKE_CURRENT_BINARY_DIR}/rust-target
    ${CARGO} test --offline --quiet WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/bindings/rust)
  set_tests_properties(rust_binding PROPERTIES LABELS "capi;rust" TIMEOUT 900)
endif()

# C ABI vs C++ step time (Google Benchmark; smoke-run by ctest with the bench-smoke label).
semsafe_add_benchmark(semsafe_bench_capi SOURCES bench_capi.cpp LIBS semsafe)
if(TARGET semsafe_bench_capi)
  target_include_directories(semsafe_bench_capi PRIVATE ${PROJECT_SOURCE_DIR}/capi)
endif()
