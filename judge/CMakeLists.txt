# judge/: the independent safety judge of executed trajectories (semsafe_judge). It shares no
# constraint code with the filter: Orocos KDL for kinematics, FCL for distances, its own reading of
# the model files. The conformance suite, the demo and the closed-loop tests report its figures.
find_package(orocos_kdl REQUIRED)
find_package(fcl REQUIRED)
add_library(semsafe_judge STATIC judge.cpp cell.cpp shapes.cpp)
target_include_directories(semsafe_judge PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${orocos_kdl_INCLUDE_DIRS})
# the library's data types only (Scene, MergedRules, Environment): headers of the core
target_link_libraries(semsafe_judge PUBLIC semsafe::core PRIVATE ${orocos_kdl_LIBRARIES} fcl nlohmann_json::nlohmann_json)
target_compile_options(semsafe_judge PRIVATE ${SEMSAFE_WARNING_FLAGS})
set_target_properties(semsafe_judge PROPERTIES POSITION_INDEPENDENT_CODE ON)
