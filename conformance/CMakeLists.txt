# conformance/: the scenario library shared with semsafe-demo, and the 500 Hz certification tool.

# --- scenarios: Table 4 scenes and seeded randomized adversarial episodes -------------------------
# The filter under test is the C ABI of the shared library (semsafe::semsafe, include dir capi/): what
# vendors link. The core is still needed for the simulator, the scenarios and the judge.
add_library(semsafe_conformance_lib STATIC scenario.cpp)
target_include_directories(semsafe_conformance_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(semsafe_conformance_lib PUBLIC semsafe::semsafe semsafe::core semsafe_judge)
target_compile_options(semsafe_conformance_lib PRIVATE ${SEMSAFE_WARNING_FLAGS})

# The demo (defined at the top level) runs the same scenarios, so both agree on Table 4.
target_link_libraries(semsafe-demo PRIVATE semsafe_conformance_lib semsafe::semsafe)

# --- the allocation counter, shared with the tests (tests/CMakeLists.txt: semsafe_test_support) -----
# semsafe_alloc_counter (alloc_counter.hpp): alloc_counter.cpp replaces malloc & co. and operator
# new/delete in the executable it is linked into, counting per thread while armed; under
# AddressSanitizer (which owns them) alloc_counter_sanitizer.cpp counts through the sanitizer's
# allocation hooks instead. Executables only (initial-exec TLS).
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  set(_alloc_counter ${CMAKE_CURRENT_SOURCE_DIR}/alloc_counter_sanitizer.cpp)
else()
  set(_alloc_counter ${CMAKE_CURRENT_SOURCE_DIR}/alloc_counter.cpp)
endif()
add_library(semsafe_alloc_counter STATIC ${_alloc_counter})
target_include_directories(semsafe_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_options(semsafe_alloc_counter PRIVATE ${SEMSAFE_WARNING_FLAGS})

# --- semsafe-conformance ---------------------------------------------------------------------------
find_package(Threads REQUIRED)
add_executable(semsafe-conformance conformance_main.cpp certificate.cpp)
target_link_libraries(semsafe-conformance PRIVATE semsafe_conformance_lib semsafe_alloc_counter semsafe::semsafe semsafe::core Threads::Threads
                                                  nlohmann_json::nlohmann_json)
target_compile_options(semsafe-conformance PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(semsafe-conformance PRIVATE
  SEMSAFE_CONFORMANCE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  SEMSAFE_CONFORMANCE_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/semsafe/conformance")
set_target_properties(semsafe-conformance PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

install(TARGETS semsafe-conformance RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES plot_certificate.py DESTINATION ${CMAKE_INSTALL_DATADIR}/semsafe/conformance)

# --- semsafe-soak: randomized adversarial episodes by family, judged by the independent judge ------
add_executable(semsafe-soak soak_main.cpp)
target_link_libraries(semsafe-soak PRIVATE semsafe_conformance_lib semsafe::semsafe semsafe::core Threads::Threads nlohmann_json::nlohmann_json)
target_compile_options(semsafe-soak PRIVATE ${SEMSAFE_WARNING_FLAGS})
set_target_properties(semsafe-soak PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS semsafe-soak RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
