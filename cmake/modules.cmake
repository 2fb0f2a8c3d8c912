# The core's modules and their layering: the one table of what each module may include. Read by
# the root CMakeLists.txt (one target per module, all bundled into semsafe_core) and by
# cmake/check_layering.cmake (the `layering` test, which also checks src/README.md's table).
#
# semsafe_module(<name> [HEADER_ONLY]
#   [PUBLIC <modules...>]               core modules its public headers include
#   [PRIVATE <modules...>]              core modules only its sources (src/<name>/) include
#   [THIRD_PARTY_PUBLIC <deps...>]      third-party libraries its public headers include
#   [THIRD_PARTY_PRIVATE <deps...>]     third-party libraries only its sources include
#   [HEADERS <files...>])               public headers of the module besides the default ones
#
# A module's files may include its own headers, those of the modules it names and, transitively,
# whatever those may include. Its headers are include/semsafe/<name>.hpp, everything under
# include/semsafe/<name>/, the HEADERS listed here (relative to include/semsafe/) and its private
# headers in src/<name>/. Third-party names: Eigen, urdfdom, libccd, SuiteSparse, nlohmann_json
# (the root CMakeLists.txt maps them to targets). Modules are listed bottom-up.
# The transport (src/rtde, src/dds, include/semsafe/{rtde,dds}) and the clients are not core
# modules: no core module includes them.

set(SEMSAFE_CORE_MODULES)
function(semsafe_module name)
  cmake_parse_arguments(M "HEADER_ONLY" "" "PUBLIC;PRIVATE;THIRD_PARTY_PUBLIC;THIRD_PARTY_PRIVATE;HEADERS" ${ARGN})
  if(M_UNPARSED_ARGUMENTS)
    message(FATAL_ERROR "cmake/modules.cmake: semsafe_module(${name}): unknown arguments ${M_UNPARSED_ARGUMENTS}")
  endif()
  set(SEMSAFE_CORE_MODULES ${SEMSAFE_CORE_MODULES} ${name} PARENT_SCOPE)
  foreach(key HEADER_ONLY PUBLIC PRIVATE THIRD_PARTY_PUBLIC THIRD_PARTY_PRIVATE HEADERS)
    set(SEMSAFE_MODULE_${name}_${key} ${M_${key}} PARENT_SCOPE)
  endforeach()
endfunction()

# module               may include (core modules)                    third-party
semsafe_module(io                                                    THIRD_PARTY_PRIVATE Eigen nlohmann_json
  HEADERS error.hpp version.hpp)
semsafe_module(util HEADER_ONLY)
semsafe_module(model     PUBLIC io                                   THIRD_PARTY_PUBLIC Eigen
                                                                     THIRD_PARTY_PRIVATE urdfdom nlohmann_json
  HEADERS joint_layout.hpp)
semsafe_module(dynamics  PUBLIC model                                THIRD_PARTY_PUBLIC Eigen)
semsafe_module(geometry  PRIVATE io                                  THIRD_PARTY_PUBLIC Eigen
                                                                     THIRD_PARTY_PRIVATE libccd)
semsafe_module(qp        PRIVATE io                                  THIRD_PARTY_PUBLIC Eigen
                                                                     THIRD_PARTY_PRIVATE SuiteSparse
  HEADERS qp_sparse.hpp)
semsafe_module(semantics PUBLIC geometry util PRIVATE model          THIRD_PARTY_PUBLIC Eigen
                                                                     THIRD_PARTY_PRIVATE nlohmann_json
  HEADERS scene.hpp rules.hpp llm_rules.hpp scene_buffer.hpp)
# barriers: the row builders (include/semsafe/barriers/) use the model, the dynamics, the shapes
# and the compiled scene (semantics::CompiledScene for the semantic rows).
semsafe_module(barriers  PUBLIC model dynamics geometry semantics  THIRD_PARTY_PUBLIC Eigen)
semsafe_module(filter    PUBLIC barriers geometry model semantics PRIVATE dynamics qp
                                                                     THIRD_PARTY_PUBLIC Eigen
  HEADERS impedance.hpp)
semsafe_module(sim       PUBLIC dynamics model                       THIRD_PARTY_PUBLIC Eigen)
