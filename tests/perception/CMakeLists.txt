semsafe_add_test(perception_test SOURCES perception_test.cpp LIBS semsafe_perception semsafe::core LABELS perception)
semsafe_add_test(perception_closed_loop_test SOURCES closed_loop_test.cpp LIBS semsafe_perception semsafe::core LABELS perception)
target_include_directories(perception_closed_loop_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../filter)
semsafe_add_test(perception_ply_test SOURCES ply_test.cpp LIBS semsafe_perception semsafe::core LABELS perception)
