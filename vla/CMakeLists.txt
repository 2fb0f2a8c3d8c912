# vla/ — the GF-VLA reference client: Eigen inference of the trained planner (semsafe_vla) and the
# filter-in-the-loop plan executor (semsafe-vla-exec). The Python side (training, planning CLI)
# lives in vla/semsafe_vla and needs no build.
add_library(semsafe_vla STATIC src/planner.cpp src/features.cpp)
add_library(semsafe::vla ALIAS semsafe_vla)
target_include_directories(semsafe_vla PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(semsafe_vla PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_options(semsafe_vla PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_features(semsafe_vla PUBLIC cxx_std_20)

add_executable(semsafe-vla-graph-plan src/plan_main.cpp)
target_link_libraries(semsafe-vla-graph-plan PRIVATE semsafe_vla nlohmann_json::nlohmann_json)
target_compile_options(semsafe-vla-graph-plan PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(semsafe-vla-graph-plan PRIVATE SEMSAFE_VLA_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")

add_executable(semsafe-vla-exec src/exec.cpp)
# the verdict comes from the independent judge (judge/)
target_link_libraries(semsafe-vla-exec PRIVATE semsafe::core semsafe_judge nlohmann_json::nlohmann_json)
target_compile_options(semsafe-vla-exec PRIVATE ${SEMSAFE_WARNING_FLAGS})
if(TARGET semsafe_dds)
  # --dds: the plan runs through a semsafe-control-node over Cyclone DDS
  target_link_libraries(semsafe-vla-exec PRIVATE semsafe_dds)
  target_compile_definitions(semsafe-vla-exec PRIVATE SEMSAFE_VLA_HAVE_DDS=1)
endif()
