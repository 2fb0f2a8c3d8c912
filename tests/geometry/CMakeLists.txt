# Geometry tests: unit/property tests, the FCL cross-check (FCL is a test-only dependency) and the
# distance benchmark against FCL.
find_package(fcl QUIET)

semsafe_add_test(semsafe_test_geometry SOURCES geometry_test.cpp fit_test.cpp LIBS PkgConfig::CCD LABELS geometry)

if(fcl_FOUND)
  semsafe_add_test(semsafe_test_geometry_fcl SOURCES fcl_compare_test.cpp LIBS fcl LABELS geometry)
  target_compile_definitions(semsafe_test_geometry_fcl PRIVATE SEMSAFE_HAVE_FCL)
  semsafe_add_benchmark(semsafe_bench_geometry SOURCES ${PROJECT_SOURCE_DIR}/tests/bench/geometry_bench.cpp LIBS fcl)
  if(TARGET semsafe_bench_geometry)
    target_compile_definitions(semsafe_bench_geometry PRIVATE SEMSAFE_HAVE_FCL)
    target_include_directories(semsafe_bench_geometry PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  endif()
else()
  message(WARNING "FCL not found: the geometry cross-check against FCL and its benchmark are skipped")
endif()
