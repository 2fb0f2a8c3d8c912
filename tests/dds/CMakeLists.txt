# DDS transport tests (label "dds"); built only when src/dds is (SEMSAFE_WITH_DDS).
if(NOT TARGET semsafe_dds)
  return()
endif()
set(_dds_logs ${CMAKE_CURRENT_BINARY_DIR}/logs)
file(MAKE_DIRECTORY ${_dds_logs})

semsafe_add_test(dds_types_test SOURCES dds_types_test.cpp LIBS semsafe_dds LABELS dds)
set_tests_properties(dds_types_test PROPERTIES TIMEOUT 60)

semsafe_add_test(dds_control_test SOURCES dds_control_test.cpp LIBS semsafe_dds LABELS dds)
set_tests_properties(dds_control_test PROPERTIES TIMEOUT 60)

semsafe_add_test(dds_nodes_test SOURCES dds_nodes_test.cpp LIBS semsafe_dds semsafe_judge nlohmann_json::nlohmann_json LABELS dds)
target_compile_definitions(dds_nodes_test PRIVATE
  SEMSAFE_SEMANTIC_NODE="$<TARGET_FILE:semsafe-semantic-node>"
  SEMSAFE_CONTROL_NODE="$<TARGET_FILE:semsafe-control-node>"
  SEMSAFE_DDS_TEST_LOG_DIR="${_dds_logs}")
add_dependencies(dds_nodes_test semsafe-semantic-node semsafe-control-node)
set_tests_properties(dds_nodes_test PROPERTIES TIMEOUT 120)

# End to end over RTDE: needs src/rtde (semsafe-ursim, the RTDE plant).
if(TARGET semsafe-ursim)
  semsafe_add_test(dds_e2e_test SOURCES dds_e2e_test.cpp LIBS semsafe_dds semsafe_judge nlohmann_json::nlohmann_json LABELS dds)
  target_compile_definitions(dds_e2e_test PRIVATE
    SEMSAFE_SEMANTIC_NODE="$<TARGET_FILE:semsafe-semantic-node>"
    SEMSAFE_CONTROL_NODE="$<TARGET_FILE:semsafe-control-node>"
    SEMSAFE_URSIM="$<TARGET_FILE:semsafe-ursim>"
    SEMSAFE_DDS_TEST_LOG_DIR="${_dds_logs}")
  add_dependencies(dds_e2e_test semsafe-semantic-node semsafe-control-node semsafe-ursim)
  set_tests_properties(dds_e2e_test PROPERTIES TIMEOUT 150)
endif()

# The two nodes in two network namespaces (veth pair, a Cyclone config per side); skipped with
# the reason when ip netns is not permitted.
semsafe_add_test(dds_netns_test SOURCES dds_netns_test.cpp LIBS semsafe_dds semsafe_judge nlohmann_json::nlohmann_json LABELS dds)
target_compile_definitions(dds_netns_test PRIVATE
  SEMSAFE_SEMANTIC_NODE="$<TARGET_FILE:semsafe-semantic-node>"
  SEMSAFE_CONTROL_NODE="$<TARGET_FILE:semsafe-control-node>"
  SEMSAFE_DDS_TEST_LOG_DIR="${_dds_logs}")
add_dependencies(dds_netns_test semsafe-semantic-node semsafe-control-node)
set_tests_properties(dds_netns_test PROPERTIES TIMEOUT 60)

# The semantic node watching live scene files, and the chain perception → semantic → control
# node (needs perception/ for semsafe-perceive).
if(TARGET semsafe-perceive)
  semsafe_add_test(dds_watch_test SOURCES dds_watch_test.cpp LIBS semsafe_dds semsafe_judge nlohmann_json::nlohmann_json LABELS dds)
  target_compile_definitions(dds_watch_test PRIVATE
    SEMSAFE_SEMANTIC_NODE="$<TARGET_FILE:semsafe-semantic-node>"
    SEMSAFE_CONTROL_NODE="$<TARGET_FILE:semsafe-control-node>"
    SEMSAFE_PERCEIVE="$<TARGET_FILE:semsafe-perceive>"
    SEMSAFE_DDS_TEST_LOG_DIR="${_dds_logs}")
  add_dependencies(dds_watch_test semsafe-semantic-node semsafe-control-node semsafe-perceive)
  # RUN_SERIAL: the perception stream renders and perceives at full CPU for ≈ 10 s; it must not
  # share the 2 cores with the 500 Hz timing tests (dds_nodes/control/e2e).
  set_tests_properties(dds_watch_test PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
endif()
