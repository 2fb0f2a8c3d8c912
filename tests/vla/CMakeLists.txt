# tests/vla — the GF-VLA reference client (label "vla").
semsafe_add_test(vla_planner_test SOURCES vla_planner_test.cpp LIBS semsafe_vla nlohmann_json::nlohmann_json LABELS vla)
target_compile_definitions(vla_planner_test PRIVATE
  SEMSAFE_VLA_WEIGHTS="${PROJECT_SOURCE_DIR}/vla/weights/planner.json"
  SEMSAFE_VLA_FIXTURE="${CMAKE_CURRENT_SOURCE_DIR}/data/planner_fixture.json")

find_program(SEMSAFE_VLA_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SEMSAFE_VLA_PYTHON)
  add_test(NAME vla_pipeline COMMAND ${SEMSAFE_VLA_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_pipeline.py)
  add_test(NAME vla_models COMMAND ${SEMSAFE_VLA_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_models.py)
  add_test(NAME vla_exec COMMAND ${SEMSAFE_VLA_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_exec.py
           $<TARGET_FILE:semsafe-vla-exec> ${PROJECT_SOURCE_DIR}/models)
  add_test(NAME vla_features COMMAND ${SEMSAFE_VLA_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_features.py
           $<TARGET_FILE:semsafe-vla-graph-plan> ${PROJECT_SOURCE_DIR}/models)
  set_tests_properties(vla_pipeline vla_models vla_exec vla_features PROPERTIES LABELS "vla" TIMEOUT 600 SKIP_RETURN_CODE 77)
  if(TARGET semsafe-control-node)
    # the plan over DDS through a running control node (src/dds, --plant sim) vs the direct mode
    add_test(NAME vla_exec_dds COMMAND ${SEMSAFE_VLA_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_exec_dds.py
             $<TARGET_FILE:semsafe-vla-exec> $<TARGET_FILE:semsafe-control-node> ${PROJECT_SOURCE_DIR}/models)
    set_tests_properties(vla_exec_dds PROPERTIES LABELS "vla;dds" TIMEOUT 180 SKIP_RETURN_CODE 77)
  endif()
endif()
