if(NOT orocos_kdl_FOUND)
  message(FATAL_ERROR "Orocos KDL (liborocos-kdl-dev) is required for the dynamics reference tests; run scripts/setup-deps.sh")
endif()
find_package(nlohmann_json REQUIRED)
semsafe_add_test(dynamics_test SOURCES dynamics_test.cpp
  LIBS ${orocos_kdl_LIBRARIES} nlohmann_json::nlohmann_json LABELS dynamics)
target_include_directories(dynamics_test PRIVATE ${orocos_kdl_INCLUDE_DIRS})
semsafe_add_benchmark(semsafe_bench_dynamics SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/../bench/dynamics_bench.cpp
  LIBS ${orocos_kdl_LIBRARIES} nlohmann_json::nlohmann_json)
if(TARGET semsafe_bench_dynamics)
  target_include_directories(semsafe_bench_dynamics PRIVATE ${orocos_kdl_INCLUDE_DIRS} ${CMAKE_CURRENT_SOURCE_DIR})
endif()
