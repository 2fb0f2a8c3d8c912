# conformance/: the scenario library shared with semsafe-demo, and the 500 Hz certification tool.

# --- scenarios: Table 4 scenes and seeded randomized adversarial episodes -------------------------
add_library(semsafe_conformance_lib STATIC scenario.cpp)
target_include_directories(semsafe_conformance_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(semsafe_conformance_lib PUBLIC semsafe::core)
target_compile_options(semsafe_conformance_lib PRIVATE ${SEMSAFE_WARNING_FLAGS})

# The demo (defined at the top level) runs the same scenarios, so both agree on Table 4.
target_link_libraries(semsafe-demo PRIVATE semsafe_conformance_lib)

# --- semsafe-conformance ---------------------------------------------------------------------------
# alloc_interposer.cpp replaces malloc & co. and operator new/delete in this executable only;
# under AddressSanitizer (which owns them) the sanitizer's allocation hooks count instead.
find_package(Threads REQUIRED)
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  set(_alloc_counter alloc_hooks_sanitizer.cpp)
else()
  set(_alloc_counter alloc_interposer.cpp)
endif()
add_executable(semsafe-conformance conformance_main.cpp certificate.cpp ${_alloc_counter})
target_link_libraries(semsafe-conformance PRIVATE semsafe_conformance_lib Threads::Threads nlohmann_json::nlohmann_json)
target_compile_options(semsafe-conformance PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(semsafe-conformance PRIVATE
  SEMSAFE_CONFORMANCE_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  SEMSAFE_CONFORMANCE_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/semsafe/conformance")
set_target_properties(semsafe-conformance PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

install(TARGETS semsafe-conformance RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES plot_certificate.py DESTINATION ${CMAKE_INSTALL_DATADIR}/semsafe/conformance)
