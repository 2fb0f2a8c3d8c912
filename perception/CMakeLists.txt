# perception/ — RGB-D reference client (issue 9): library semsafe_perception + CLI semsafe-perceive.
find_package(PNG REQUIRED)

add_library(semsafe_perception STATIC
  src/io.cpp src/ply.cpp src/synth.cpp src/pipeline.cpp src/tracker.cpp src/eval.cpp)
add_library(semsafe::perception ALIAS semsafe_perception)
target_include_directories(semsafe_perception PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(semsafe_perception PUBLIC semsafe::core PRIVATE PNG::PNG nlohmann_json::nlohmann_json)
target_compile_definitions(semsafe_perception PRIVATE SEMSAFE_PERCEPTION_MODEL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/model")
target_compile_options(semsafe_perception PRIVATE ${SEMSAFE_WARNING_FLAGS})

add_executable(semsafe-perceive src/cli.cpp)
target_link_libraries(semsafe-perceive PRIVATE semsafe_perception nlohmann_json::nlohmann_json)
target_compile_options(semsafe-perceive PRIVATE ${SEMSAFE_WARNING_FLAGS})
