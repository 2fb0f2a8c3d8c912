# RTDE client, ArmConnection, URScript program emulation and semsafe-ursim (label "rtde").
# Every server is started by the test on 127.0.0.1 with ephemeral ports (--port 0) and stopped.
if(NOT TARGET semsafe_rtde)
  return()
endif()
semsafe_add_test(rtde_protocol_test SOURCES rtde_protocol_test.cpp LIBS semsafe::rtde LABELS rtde)
semsafe_add_test(rtde_client_test SOURCES rtde_client_test.cpp LIBS semsafe::rtde LABELS rtde)
semsafe_add_test(rtde_arm_test SOURCES rtde_arm_test.cpp LIBS semsafe::rtde LABELS rtde)
target_compile_definitions(rtde_arm_test PRIVATE SEMSAFE_URSIM_EXE="$<TARGET_FILE:semsafe-ursim>")
add_dependencies(rtde_arm_test semsafe-ursim)
add_test(NAME rtde_python_peer_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/rtde_peer.py --ursim $<TARGET_FILE:semsafe-ursim>)
set_tests_properties(rtde_python_peer_test PROPERTIES LABELS rtde TIMEOUT 120)
