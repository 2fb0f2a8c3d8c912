# perception/ — RGB-D reference client: library semsafe_perception + CLI semsafe-perceive.
find_package(PNG REQUIRED)

add_library(semsafe_perception STATIC
  src/io.cpp src/ply.cpp src/synth.cpp src/pipeline.cpp src/tracker.cpp src/eval.cpp src/mujoco_render.cpp)
add_library(semsafe::perception ALIAS semsafe_perception)
target_include_directories(semsafe_perception PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(semsafe_perception PUBLIC semsafe::core PRIVATE PNG::PNG nlohmann_json::nlohmann_json)
set_source_files_properties(src/io.cpp PROPERTIES COMPILE_DEFINITIONS "SEMSAFE_PERCEPTION_MODEL_DIR=\"${CMAKE_CURRENT_SOURCE_DIR}/model\"")
target_compile_options(semsafe_perception PRIVATE ${SEMSAFE_WARNING_FLAGS})

# Optional peer depth renderer (render_depth_mujoco): Debian's MuJoCo 2.2 through a headless EGL
# context on Mesa (libmujoco-dev, libegl-dev, libopengl-dev; scripts/deps/perception.txt).
# (the Debian mujocoConfig.cmake names a non-existent qhull include dir: plain find_library)
find_path(SEMSAFE_PERC_MUJOCO_INCLUDE_DIR mujoco/mujoco.h)
find_library(SEMSAFE_PERC_MUJOCO_LIBRARY mujoco)
find_path(SEMSAFE_EGL_INCLUDE_DIR EGL/egl.h)
find_library(SEMSAFE_EGL_LIBRARY EGL)
find_library(SEMSAFE_OPENGL_LIBRARY OpenGL)
if(SEMSAFE_WITH_MUJOCO AND SEMSAFE_PERC_MUJOCO_INCLUDE_DIR AND SEMSAFE_PERC_MUJOCO_LIBRARY AND SEMSAFE_EGL_INCLUDE_DIR AND SEMSAFE_EGL_LIBRARY
   AND SEMSAFE_OPENGL_LIBRARY)
  target_link_libraries(semsafe_perception PRIVATE ${SEMSAFE_PERC_MUJOCO_LIBRARY} ${SEMSAFE_EGL_LIBRARY} ${SEMSAFE_OPENGL_LIBRARY})
  target_include_directories(semsafe_perception PRIVATE ${SEMSAFE_PERC_MUJOCO_INCLUDE_DIR} ${SEMSAFE_EGL_INCLUDE_DIR})
  target_compile_definitions(semsafe_perception PRIVATE SEMSAFE_PERCEPTION_WITH_MUJOCO=1)
  message(STATUS "perception: MuJoCo + EGL peer renderer enabled (${SEMSAFE_PERC_MUJOCO_LIBRARY})")
else()
  target_compile_definitions(semsafe_perception PRIVATE SEMSAFE_PERCEPTION_WITH_MUJOCO=0)
  message(STATUS "perception: MuJoCo/EGL not found, render_depth_mujoco disabled")
endif()

add_executable(semsafe-perceive src/cli.cpp)
target_link_libraries(semsafe-perceive PRIVATE semsafe_perception nlohmann_json::nlohmann_json)
target_compile_options(semsafe-perceive PRIVATE ${SEMSAFE_WARNING_FLAGS})
