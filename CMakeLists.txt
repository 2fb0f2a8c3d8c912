cmake_minimum_required(VERSION 3.25)
project(semsafe VERSION 0.1.0 DESCRIPTION "Real-time semantic safety filter (OSCBF) SDK" LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
find_package(PkgConfig REQUIRED)

option(SEMSAFE_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(SEMSAFE_BUILD_TESTS "Build the test suite" ON)
option(SEMSAFE_BUILD_BENCHMARKS "Build the Google Benchmark executables" ON)

# --- required dependencies (Debian packages, see scripts/setup-deps.sh) --------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
pkg_check_modules(URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
pkg_check_modules(CCD REQUIRED IMPORTED_TARGET ccd)
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(AMD_LIBRARY amd REQUIRED)
find_library(LDL_LIBRARY ldl REQUIRED)
find_library(SUITESPARSECONFIG_LIBRARY suitesparseconfig REQUIRED)

# --- optional parts: default ON when their packages are present ----------------------------------
find_package(CycloneDDS QUIET)
find_package(fcl QUIET)
pkg_check_modules(MUJOCO QUIET IMPORTED_TARGET mujoco)
if(NOT MUJOCO_FOUND)
  find_library(MUJOCO_LIBRARY mujoco)
  find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h)
endif()
set(_have_mujoco OFF)
if(MUJOCO_FOUND OR (MUJOCO_LIBRARY AND MUJOCO_INCLUDE_DIR))
  set(_have_mujoco ON)
endif()
option(SEMSAFE_WITH_DDS "Build the Cyclone DDS transport" ${CycloneDDS_FOUND})
option(SEMSAFE_WITH_MUJOCO "Build MuJoCo cross-checks and rendering" ${_have_mujoco})
option(SEMSAFE_WITH_PERCEPTION "Build the perception reference client" ON)
option(SEMSAFE_WITH_VLA "Build the GF-VLA reference client" ON)

set(SEMSAFE_WARNING_FLAGS -Wall -Wextra -Wpedantic)
if(SEMSAFE_WARNINGS_AS_ERRORS)
  list(APPEND SEMSAFE_WARNING_FLAGS -Werror)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    # GCC 12 reports false -Wrestrict positives inside libstdc++'s std::string concatenation at
    # -O2/-O3 (GCC bug 105329); keep them visible as warnings, not errors.
    list(APPEND SEMSAFE_WARNING_FLAGS -Wno-error=restrict)
  endif()
endif()

# --- the core library ----------------------------------------------------------------------------
# One OBJECT library per core module (semsafe_<module>, the sources of src/<module>/), each linking
# only the modules and third-party libraries cmake/modules.cmake allows it; the `layering` test
# (cmake/check_layering.cmake) checks every #include of the core against the same table. The core
# never includes transport (rtde/, dds/), bindings or clients: those folders build their own
# targets on top of semsafe::core or semsafe::semsafe.
include(cmake/modules.cmake)
add_library(semsafe::SuiteSparse INTERFACE IMPORTED)
set_target_properties(semsafe::SuiteSparse PROPERTIES INTERFACE_INCLUDE_DIRECTORIES ${CHOLMOD_INCLUDE_DIR}
  INTERFACE_LINK_LIBRARIES "${CHOLMOD_LIBRARY};${AMD_LIBRARY};${LDL_LIBRARY};${SUITESPARSECONFIG_LIBRARY}")
set(SEMSAFE_THIRD_PARTY_Eigen Eigen3::Eigen)
set(SEMSAFE_THIRD_PARTY_urdfdom PkgConfig::URDFDOM)
set(SEMSAFE_THIRD_PARTY_libccd PkgConfig::CCD)
set(SEMSAFE_THIRD_PARTY_SuiteSparse semsafe::SuiteSparse)
set(SEMSAFE_THIRD_PARTY_nlohmann_json nlohmann_json::nlohmann_json)

set(SEMSAFE_DEFAULT_STEP_BUDGET_S "0" CACHE STRING "default wall-time budget of a filter step [s] (0 = none, deterministic; a real-time deployment sets e.g. 1e-3)")
configure_file(cmake/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/include/semsafe/version.hpp @ONLY)
set(SEMSAFE_PUBLIC_INCLUDE_DIRS
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
foreach(m IN LISTS SEMSAFE_CORE_MODULES)
  set(_t semsafe_${m})
  if(SEMSAFE_MODULE_${m}_HEADER_ONLY)
    add_library(${_t} INTERFACE)
    set(_public INTERFACE)
    set(_private INTERFACE)
  else()
    file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${m}/*.cpp)
    add_library(${_t} OBJECT ${_src})
    set(_public PUBLIC)
    set(_private PRIVATE)
    target_include_directories(${_t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
    target_compile_options(${_t} PRIVATE ${SEMSAFE_WARNING_FLAGS})
  endif()
  target_include_directories(${_t} ${_public} ${SEMSAFE_PUBLIC_INCLUDE_DIRS})
  foreach(_scope PUBLIC PRIVATE)
    foreach(_dep IN LISTS SEMSAFE_MODULE_${m}_${_scope})
      target_link_libraries(${_t} ${_${_scope}} semsafe_${_dep})
    endforeach()
    foreach(_dep IN LISTS SEMSAFE_MODULE_${m}_THIRD_PARTY_${_scope})
      if(NOT DEFINED SEMSAFE_THIRD_PARTY_${_dep})
        message(FATAL_ERROR "cmake/modules.cmake: module ${m}: unknown third-party name '${_dep}'")
      endif()
      target_link_libraries(${_t} ${_${_scope}} ${SEMSAFE_THIRD_PARTY_${_dep}})
    endforeach()
  endforeach()
endforeach()
# The models' paths go to the one file that reads them: every other object's command line stays
# the same across checkouts (a compiler cache shared by two worktrees hits).
set_source_files_properties(src/model/model.cpp PROPERTIES COMPILE_DEFINITIONS
  "SEMSAFE_SOURCE_MODELS_DIR=\"${CMAKE_CURRENT_SOURCE_DIR}/models\";SEMSAFE_INSTALL_MODELS_DIR=\"${CMAKE_INSTALL_FULL_DATADIR}/semsafe/models\"")

# semsafe_core (semsafe::core): the C++ API, a static PIC library bundling every module's objects,
# for C++ users and the tests. semsafe (semsafe::semsafe): the shared library with the stable C ABI
# (capi/semsafe.h); it embeds the core and exports only semsafe_* symbols.
add_library(semsafe_core STATIC)
add_library(semsafe::core ALIAS semsafe_core)
target_include_directories(semsafe_core PUBLIC ${SEMSAFE_PUBLIC_INCLUDE_DIRS})
list(TRANSFORM SEMSAFE_CORE_MODULES PREPEND semsafe_ OUTPUT_VARIABLE _module_targets)
target_link_libraries(semsafe_core PUBLIC ${_module_targets})
set_target_properties(semsafe_core PROPERTIES EXPORT_NAME core)

file(GLOB SEMSAFE_CAPI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/capi/*.cpp)
add_library(semsafe SHARED ${SEMSAFE_CAPI_SOURCES})
add_library(semsafe::semsafe ALIAS semsafe)
target_include_directories(semsafe PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/capi> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(semsafe PRIVATE semsafe_core)
target_link_options(semsafe PRIVATE -Wl,--exclude-libs,ALL -Wl,--no-undefined
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/capi/semsafe.map)
set_property(TARGET semsafe APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/capi/semsafe.map)
target_compile_options(semsafe PRIVATE ${SEMSAFE_WARNING_FLAGS})
target_compile_definitions(semsafe PRIVATE SEMSAFE_BUILDING_LIBRARY)
set_target_properties(semsafe PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR} EXPORT_NAME semsafe)

# --- command-line tools ----------------------------------------------------------------------------
add_executable(semsafe-info examples/semsafe_info.cpp)
target_link_libraries(semsafe-info PRIVATE semsafe::core)
target_compile_options(semsafe-info PRIVATE ${SEMSAFE_WARNING_FLAGS})
add_executable(semsafe-demo examples/semsafe_demo.cpp)
target_link_libraries(semsafe-demo PRIVATE semsafe::core)
target_compile_options(semsafe-demo PRIVATE ${SEMSAFE_WARNING_FLAGS})

# --- components built on top of the core: transport, conformance, reference clients -----------------
# Each folder owns its CMakeLists.txt (targets, install rules); the tests live in tests/<folder>.
option(SEMSAFE_WITH_RTDE "Build the UR RTDE client and the UR controller simulator" ON)
# The conformance suite is part of the product (the demo shares its scenarios): always built, with
# the independent judge whose figures it reports (judge/: needs Orocos KDL and FCL).
set(SEMSAFE_WITH_CONFORMANCE ON)
set(SEMSAFE_WITH_JUDGE ON)
foreach(_component judge:judge rtde:src/rtde dds:src/dds conformance:conformance perception:perception vla:vla)
  string(REPLACE ":" ";" _pair ${_component})
  list(GET _pair 0 _key)
  list(GET _pair 1 _dir)
  string(TOUPPER ${_key} _key)
  if(SEMSAFE_WITH_${_key} AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_dir}/CMakeLists.txt)
    add_subdirectory(${_dir})
  endif()
endforeach()

# --- install + package config ----------------------------------------------------------------------
install(TARGETS semsafe semsafe-info semsafe-demo EXPORT semsafeTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES capi/semsafe.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/semsafe/models)
install(EXPORT semsafeTargets NAMESPACE semsafe:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/semsafe)
configure_package_config_file(cmake/semsafeConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/semsafeConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/semsafe)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/semsafeConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/semsafeConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/semsafeConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/semsafe)
# relocatable .pc: the prefix is found relative to the .pc file itself
file(RELATIVE_PATH SEMSAFE_PC_RELATIVE_PREFIX "/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/")
string(REGEX REPLACE "/$" "" SEMSAFE_PC_RELATIVE_PREFIX "${SEMSAFE_PC_RELATIVE_PREFIX}")
configure_file(cmake/semsafe.pc.in ${CMAKE_CURRENT_BINARY_DIR}/semsafe.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/semsafe.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# --- tests and benchmarks ----------------------------------------------------------------------------
if(SEMSAFE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

message(STATUS "semsafe ${PROJECT_VERSION}: DDS=${SEMSAFE_WITH_DDS} MuJoCo=${SEMSAFE_WITH_MUJOCO} "
               "FCL=${fcl_FOUND} perception=${SEMSAFE_WITH_PERCEPTION} VLA=${SEMSAFE_WITH_VLA}")
