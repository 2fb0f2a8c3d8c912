# semsafe_rtde (semsafe::rtde): UR RTDE client, ArmConnection and the URScript control program;
# semsafe-ursim: a UR controller simulator speaking RTDE. Transport, not core: links semsafe::core.
set(_script ${CMAKE_CURRENT_SOURCE_DIR}/semsafe_control.script)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${_script})
file(READ ${_script} SEMSAFE_CONTROL_SCRIPT_TEXT)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/control_script.cpp.in
               ${CMAKE_CURRENT_BINARY_DIR}/control_script.cpp @ONLY)

add_library(semsafe_rtde STATIC
  protocol.cpp client.cpp arm_connection.cpp ursim.cpp ursim_session.cpp ursim_program.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/control_script.cpp)
add_library(semsafe::rtde ALIAS semsafe_rtde)
target_link_libraries(semsafe_rtde PUBLIC semsafe::core)
target_compile_features(semsafe_rtde PUBLIC cxx_std_20)
target_compile_options(semsafe_rtde PRIVATE ${SEMSAFE_WARNING_FLAGS})
set_target_properties(semsafe_rtde PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(semsafe-ursim ursim_main.cpp)
target_link_libraries(semsafe-ursim PRIVATE semsafe::rtde)
target_compile_options(semsafe-ursim PRIVATE ${SEMSAFE_WARNING_FLAGS})
install(TARGETS semsafe-ursim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES semsafe_control.script DESTINATION ${CMAKE_INSTALL_DATADIR}/semsafe/rtde)
