# Semantic layer tests: scene and rule schemas, the rule base on the paper's Table 4 scenes,
# merging, safety limits, the compiled scene and SceneBuffer (concurrency stress, zero allocations,
# staleness), the LLM client against an in-process fake endpoint on 127.0.0.1 (no internet).
semsafe_add_test(semsafe_test_semantics
  SOURCES scene_test.cpp rules_test.cpp scene_buffer_test.cpp llm_test.cpp
  LIBS nlohmann_json::nlohmann_json
  LABELS semantics)

# The triple buffer's synchronisation under ThreadSanitizer: the header-only TripleBuffer is the
# exact code SceneBuffer uses, so this test needs no sanitized build of the core.
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS -fsanitize=thread)
set(CMAKE_REQUIRED_LINK_OPTIONS -fsanitize=thread)
check_cxx_source_compiles("int main() { return 0; }" SEMSAFE_HAVE_TSAN)
unset(CMAKE_REQUIRED_FLAGS)
unset(CMAKE_REQUIRED_LINK_OPTIONS)
if(SEMSAFE_HAVE_TSAN)
  add_executable(semsafe_test_triple_buffer_tsan triple_buffer_tsan_test.cpp)
  target_include_directories(semsafe_test_triple_buffer_tsan PRIVATE ${PROJECT_SOURCE_DIR}/include)
  target_compile_options(semsafe_test_triple_buffer_tsan PRIVATE ${SEMSAFE_WARNING_FLAGS} -fsanitize=thread -O1 -g)
  target_link_options(semsafe_test_triple_buffer_tsan PRIVATE -fsanitize=thread)
  add_test(NAME semsafe_test_triple_buffer_tsan COMMAND semsafe_test_triple_buffer_tsan)
  set_tests_properties(semsafe_test_triple_buffer_tsan PROPERTIES LABELS "semantics;tsan" TIMEOUT 600
    ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1 exitcode=66")
else()
  message(WARNING "ThreadSanitizer not available: semsafe_test_triple_buffer_tsan skipped")
endif()
