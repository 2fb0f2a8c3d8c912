# Simulator tests: closed forms, conservation, actuation models, bad input, allocations
# (sim_test.cpp), and MuJoCo as an independent plant (mujoco_compare_test.cpp, test-only dependency:
# Debian libmujoco-dev). Without MuJoCo the comparison is not registered and configure says so.
semsafe_add_test(semsafe_test_sim SOURCES sim_test.cpp LABELS sim)

find_path(SEMSAFE_SIM_MUJOCO_INCLUDE_DIR mujoco/mujoco.h)
find_library(SEMSAFE_SIM_MUJOCO_LIBRARY mujoco)
if(SEMSAFE_WITH_MUJOCO AND SEMSAFE_SIM_MUJOCO_INCLUDE_DIR AND SEMSAFE_SIM_MUJOCO_LIBRARY)
  semsafe_add_test(semsafe_test_sim_mujoco SOURCES mujoco_compare_test.cpp mjcf.cpp
    LIBS ${SEMSAFE_SIM_MUJOCO_LIBRARY} semsafe_judge LABELS "sim;mujoco")
  target_include_directories(semsafe_test_sim_mujoco PRIVATE ${SEMSAFE_SIM_MUJOCO_INCLUDE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  message(STATUS "sim: MuJoCo comparison enabled (${SEMSAFE_SIM_MUJOCO_LIBRARY})")
else()
  message(STATUS "sim: MuJoCo (libmujoco-dev) not found or SEMSAFE_WITH_MUJOCO=OFF: the MuJoCo plant comparison "
                 "(semsafe_test_sim_mujoco) is NOT built and NOT run")
endif()

semsafe_add_benchmark(semsafe_bench_sim SOURCES ${PROJECT_SOURCE_DIR}/tests/bench/sim_bench.cpp)
