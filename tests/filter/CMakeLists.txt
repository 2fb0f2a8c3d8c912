semsafe_add_test(filter_test SOURCES filter_test.cpp LABELS filter)
# The closed-loop episode tests (minutes in Release), the semantic-row tests and the Table 4 scenes run as ctest
# entries of their own, so ctest -j spreads them and each stays well inside its timeout under the
# sanitizers too (ASan+UBSan run them ~30x slower).
set(_filter_parts "episodes=*ForwardInvariance*:*SlackRetry*" "semantics=SemanticRows.*" "table4=*Table4*")
set(_filter_rest "")
foreach(_part IN LISTS _filter_parts)
  string(REPLACE "=" ";" _kv "${_part}")
  list(GET _kv 0 _name)
  list(GET _kv 1 _pattern)
  add_test(NAME filter_test_${_name} COMMAND filter_test --gtest_brief=1 --gtest_filter=${_pattern})
  set_tests_properties(filter_test_${_name} PROPERTIES LABELS filter TIMEOUT 600)
  string(APPEND _filter_rest ":${_pattern}")
endforeach()
# ctest starts the costliest first (on a fresh clone it has no timing history): the Release
# minutes of the episodes, and the semantic rows and Table 4 scenes, ~30x slower under ASan
set_tests_properties(filter_test_episodes PROPERTIES COST 160)
set_tests_properties(filter_test_semantics PROPERTIES COST 50)
set_tests_properties(filter_test_table4 PROPERTIES COST 40)
string(SUBSTRING "${_filter_rest}" 1 -1 _filter_rest)
set_tests_properties(filter_test PROPERTIES ENVIRONMENT "GTEST_FILTER=-${_filter_rest}")
semsafe_add_benchmark(semsafe_bench_filter SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/../bench/filter_bench.cpp)
if(TARGET semsafe_bench_filter)
  target_include_directories(semsafe_bench_filter PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()
semsafe_add_test(impedance_test SOURCES impedance_test.cpp LABELS filter)
