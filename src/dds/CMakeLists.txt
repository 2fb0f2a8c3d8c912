# Cyclone DDS transport (docs/evaluation.md): IDL types, conversions, semantic and control nodes.
# Built only with SEMSAFE_WITH_DDS (default ON when find_package(CycloneDDS) succeeds; Debian
# cyclonedds-dev, idlc from cyclonedds-tools).
if(NOT SEMSAFE_WITH_DDS)
  return()
endif()
find_package(CycloneDDS REQUIRED)

# IDL → C (idlc), compiled into one static library (generated code: no -Werror on it).
idlc_generate(TARGET semsafe_dds_idl FILES ${CMAKE_CURRENT_SOURCE_DIR}/semsafe_msgs.idl WARNINGS no-implicit-extensibility)
add_library(semsafe_dds_msgs STATIC)
target_link_libraries(semsafe_dds_msgs PRIVATE semsafe_dds_idl PUBLIC CycloneDDS::ddsc)
target_include_directories(semsafe_dds_msgs PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(semsafe_dds_msgs PROPERTIES LINKER_LANGUAGE C)

set(SEMSAFE_DDS_INSTALL_CONFIG_DIR ${CMAKE_INSTALL_FULL_DATADIR}/semsafe/dds)
add_library(semsafe_dds STATIC convert.cpp transport.cpp control.cpp plant.cpp)
add_library(semsafe::dds ALIAS semsafe_dds)
target_link_libraries(semsafe_dds PUBLIC semsafe::core semsafe_dds_msgs CycloneDDS::ddsc)
target_compile_options(semsafe_dds PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(semsafe_dds PRIVATE
  SEMSAFE_DDS_SOURCE_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config"
  SEMSAFE_DDS_INSTALL_CONFIG_DIR="${SEMSAFE_DDS_INSTALL_CONFIG_DIR}")
if(TARGET semsafe_rtde)
  # the RTDE plant (a UR controller or semsafe-ursim) for the control node
  target_sources(semsafe_dds PRIVATE rtde_plant.cpp)
  target_link_libraries(semsafe_dds PUBLIC semsafe_rtde)
  target_compile_definitions(semsafe_dds PUBLIC SEMSAFE_DDS_HAVE_RTDE=1)
endif()

add_executable(semsafe-semantic-node semantic_node.cpp)
target_link_libraries(semsafe-semantic-node PRIVATE semsafe_dds)
target_compile_options(semsafe-semantic-node PRIVATE ${SEMSAFE_WARNING_FLAGS})
add_executable(semsafe-control-node control_node.cpp)
target_link_libraries(semsafe-control-node PRIVATE semsafe_dds)
target_compile_options(semsafe-control-node PRIVATE ${SEMSAFE_WARNING_FLAGS})

install(TARGETS semsafe-semantic-node semsafe-control-node RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES config/loopback.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/semsafe/dds)
target_compile_definitions(semsafe-semantic-node PRIVATE SEMSAFE_DDS_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
target_compile_definitions(semsafe-control-node PRIVATE SEMSAFE_DDS_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
