# Installs the package into a scratch prefix and builds against it: the minimal consumer through
# find_package(semsafe) and through pkg-config, examples/vendor_controller (C++) through
# find_package and pkg-config, and examples/c_filter_loop.c through pkg-config; runs each on the
# installed models.
add_test(NAME install_consumer COMMAND ${CMAKE_COMMAND}
  -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/consumer
  -DWORK=${CMAKE_CURRENT_BINARY_DIR}/work -DEXAMPLES=${PROJECT_SOURCE_DIR}/examples -P ${CMAKE_CURRENT_SOURCE_DIR}/run_install_test.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS "install" TIMEOUT 300)
