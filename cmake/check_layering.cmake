# The `layering` test: every #include of the core's modules against cmake/modules.cmake.
#   cmake -DSOURCE_DIR=<repository> -P cmake/check_layering.cmake            check (ctest: layering)
#   cmake -DSOURCE_DIR=<repository> -DPRINT_TABLE=ON -P cmake/check_layering.cmake
#                                     print the rows of src/README.md's table as the table gives them
#
# What is checked:
#  - every header under include/semsafe/ belongs to exactly one module (a core module of the table,
#    or the transport: include/semsafe/rtde/, include/semsafe/dds/);
#  - the files of each core module (src/<module>/ and its public headers) include, of the core,
#    only the module's own headers and those of the modules it may include (transitively): both
#    "semsafe/..." headers and the private headers of other modules ("<module>/x.hpp" from src/);
#    never the transport's;
#  - their third-party includes (Eigen, urdfdom, libccd, SuiteSparse, nlohmann_json and the
#    libraries the core does not use) are those the module lists, or public ones of modules it
#    may include;
#  - src/README.md's layering table says what the table says ("may include", "third-party").
cmake_minimum_required(VERSION 3.25)
if(NOT SOURCE_DIR)
  get_filename_component(SOURCE_DIR "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
endif()
set(_table cmake/modules.cmake)
include(${SOURCE_DIR}/${_table})

set(_errors)
function(_fail)
  string(JOIN "" _msg ${ARGV})
  set(_errors ${_errors} "${_msg}" PARENT_SCOPE)
endfunction()

# --- the allowed sets: the modules a module names, and (transitively) what those may include ------
foreach(m IN LISTS SEMSAFE_CORE_MODULES)
  foreach(d IN LISTS SEMSAFE_MODULE_${m}_PUBLIC SEMSAFE_MODULE_${m}_PRIVATE)
    if(NOT d IN_LIST SEMSAFE_CORE_MODULES)
      _fail("${_table}: module ${m} names '${d}', which is not a core module")
    endif()
  endforeach()
endforeach()
foreach(m IN LISTS SEMSAFE_CORE_MODULES)
  set(_closure)
  set(_todo ${SEMSAFE_MODULE_${m}_PUBLIC} ${SEMSAFE_MODULE_${m}_PRIVATE})
  while(_todo)
    list(POP_FRONT _todo d)
    if(d STREQUAL m)
      string(REPLACE ";" ", " _list "${_closure}")
      _fail("${_table}: module ${m} depends on itself, a cycle (through some of: ${_list})")
      break()
    endif()
    if(NOT d IN_LIST _closure AND d IN_LIST SEMSAFE_CORE_MODULES)
      list(APPEND _closure ${d})
      list(APPEND _todo ${SEMSAFE_MODULE_${d}_PUBLIC} ${SEMSAFE_MODULE_${d}_PRIVATE})
    endif()
  endwhile()
  list(SORT _closure)
  set(_allowed_${m} ${_closure})
  set(_third_${m} ${SEMSAFE_MODULE_${m}_THIRD_PARTY_PUBLIC} ${SEMSAFE_MODULE_${m}_THIRD_PARTY_PRIVATE})
  foreach(d IN LISTS _closure)
    list(APPEND _third_${m} ${SEMSAFE_MODULE_${d}_THIRD_PARTY_PUBLIC})
  endforeach()
  list(REMOVE_DUPLICATES _third_${m})
endforeach()

# --- header → module --------------------------------------------------------------------------------
set(_transport rtde dds)
# _module_of(<var> <path below include/semsafe/>): the module, "transport:<dir>" or "" (none)
function(_module_of out rel)
  set(_m "")
  string(REGEX MATCH "^[^/]+" _first "${rel}")
  if(rel MATCHES "/" AND (_first IN_LIST SEMSAFE_CORE_MODULES))
    set(_m ${_first})
  elseif(rel MATCHES "/" AND (_first IN_LIST _transport))
    set(_m transport:${_first})
  else()
    foreach(m IN LISTS SEMSAFE_CORE_MODULES)
      if(rel STREQUAL "${m}.hpp" OR rel IN_LIST SEMSAFE_MODULE_${m}_HEADERS)
        set(_m ${m})
      endif()
    endforeach()
  endif()
  set(${out} "${_m}" PARENT_SCOPE)
endfunction()

foreach(m IN LISTS SEMSAFE_CORE_MODULES)
  set(_files_${m})
  foreach(h IN LISTS SEMSAFE_MODULE_${m}_HEADERS)
    string(REGEX MATCH "^[^/]+" _first "${h}")
    if(h MATCHES "/" AND (_first IN_LIST SEMSAFE_CORE_MODULES OR _first IN_LIST _transport) AND NOT _first STREQUAL m)
      _fail("${_table}: module ${m} lists ${h}, which is under another module's folder include/semsafe/${_first}/")
    endif()
    foreach(o IN LISTS SEMSAFE_CORE_MODULES)
      if(NOT o STREQUAL m AND (h IN_LIST SEMSAFE_MODULE_${o}_HEADERS OR h STREQUAL "${o}.hpp"))
        _fail("${_table}: include/semsafe/${h} is claimed by two modules, ${m} and ${o}")
      endif()
    endforeach()
  endforeach()
endforeach()

file(GLOB_RECURSE _headers RELATIVE ${SOURCE_DIR}/include/semsafe ${SOURCE_DIR}/include/semsafe/*)
list(SORT _headers)
foreach(h IN LISTS _headers)
  _module_of(_m "${h}")
  if(_m STREQUAL "")
    _fail("include/semsafe/${h} belongs to no module: put it in include/semsafe/<module>/, name it "
          "<module>.hpp, or add it to the HEADERS of its module in ${_table}")
  elseif(NOT _m MATCHES "^transport:")
    list(APPEND _files_${_m} include/semsafe/${h})
  endif()
endforeach()

# third-party headers: include prefix → library name (the names of the table, and libraries no
# core module uses)
set(_third_party_patterns
  "^(Eigen|unsupported/Eigen)/=Eigen"
  "^urdf_(parser|model|world|exception)/=urdfdom"
  "^ccd/=libccd"
  "^(amd|ldl|camd|colamd|ccolamd|cholmod.*|umfpack|spqr|SuiteSparse_config|suitesparse/.*)\\.h$=SuiteSparse"
  "^nlohmann/=nlohmann_json"
  "^dds/=CycloneDDS"
  "^mujoco/=MuJoCo"
  "^fcl/=FCL"
  "^(gtest|gmock)/=GoogleTest"
  "^benchmark/=benchmark"
  "^kdl/=orocos_kdl"
  "^png\\.h$=libpng")

# --- every include of every core file ---------------------------------------------------------------
set(_checked 0)
set(_nfiles 0)
foreach(m IN LISTS SEMSAFE_CORE_MODULES)
  file(GLOB_RECURSE _src RELATIVE ${SOURCE_DIR}
    ${SOURCE_DIR}/src/${m}/*.cpp ${SOURCE_DIR}/src/${m}/*.hpp ${SOURCE_DIR}/src/${m}/*.h
    ${SOURCE_DIR}/src/${m}/*.inl ${SOURCE_DIR}/src/${m}/*.c)
  set(_mine ${_files_${m}} ${_src})
  list(SORT _mine)
  foreach(f IN LISTS _mine)
    math(EXPR _nfiles "${_nfiles} + 1")
    get_filename_component(_dir ${SOURCE_DIR}/${f} DIRECTORY)
    file(STRINGS ${SOURCE_DIR}/${f} _lines REGEX "^[ \t]*#[ \t]*include[ \t]*[<\"]")
    foreach(line IN LISTS _lines)
      if(NOT line MATCHES "^[ \t]*#[ \t]*include[ \t]*[<\"]([^>\"]+)[>\"]")
        continue()
      endif()
      set(inc "${CMAKE_MATCH_1}")
      math(EXPR _checked "${_checked} + 1")
      set(_target "")
      set(_what "")
      string(REGEX MATCH "^[^/]+" _first "${inc}")
      if(inc MATCHES "^semsafe/(.+)$")
        _module_of(_target "${CMAKE_MATCH_1}")
        if(_target STREQUAL "")
          _fail("${f} (module ${m}) includes \"${inc}\", which belongs to no module (${_table})")
          continue()
        endif()
        set(_what "header")
      elseif(inc MATCHES "/" AND NOT EXISTS ${_dir}/${inc} AND (_first IN_LIST SEMSAFE_CORE_MODULES
             OR (_first IN_LIST _transport AND EXISTS ${SOURCE_DIR}/src/${inc})))
        # a private header of a module, through src/ on the include path
        if(_first IN_LIST _transport)
          set(_target transport:${_first})
        else()
          set(_target ${_first})
        endif()
        set(_what "private header")
      else()
        foreach(p IN LISTS _third_party_patterns)
          string(REGEX MATCH "^(.*)=([^=]+)$" _ "${p}")
          set(_re "${CMAKE_MATCH_1}")
          set(_lib "${CMAKE_MATCH_2}")
          if(inc MATCHES "${_re}" AND NOT EXISTS ${_dir}/${inc})
            if(NOT _lib IN_LIST _third_${m})
              if(_third_${m})
                string(REPLACE ";" ", " _list "${_third_${m}}")
              else()
                set(_list "none")
              endif()
              _fail("${f} (module ${m}) includes <${inc}> (${_lib}), but module ${m} may use only the "
                    "third-party libraries: ${_list} (${_table})")
            endif()
            break()
          endif()
        endforeach()
        continue()  # system headers and the module's own relative includes
      endif()
      if(_target STREQUAL m OR _target IN_LIST _allowed_${m})
        continue()
      endif()
      if(_allowed_${m})
        string(REPLACE ";" ", " _list "${_allowed_${m}}")
      else()
        set(_list "nothing")
      endif()
      if(_target MATCHES "^transport:(.*)")
        set(_target_text "the transport ${CMAKE_MATCH_1}/ (no core module may include the transport)")
      else()
        set(_target_text "module ${_target}")
      endif()
      _fail("${f} (module ${m}) includes the ${_what} \"${inc}\" of ${_target_text}, "
            "but module ${m} may include only: ${_list} (${_table})")
    endforeach()
  endforeach()
endforeach()

# --- src/README.md's table ---------------------------------------------------------------------------
function(_cell out public private)
  string(REPLACE ";" ", " _pub "${public}")
  string(REPLACE ";" ", " _priv "${private}")
  if(_pub AND _priv)
    set(_c "${_pub} (sources: ${_priv})")
  elseif(_pub)
    set(_c "${_pub}")
  elseif(_priv)
    set(_c "(sources: ${_priv})")
  else()
    set(_c "—")
  endif()
  set(${out} "${_c}" PARENT_SCOPE)
endfunction()

set(_readme ${SOURCE_DIR}/src/README.md)
file(READ ${_readme} _text)
foreach(m IN LISTS SEMSAFE_CORE_MODULES)
  _cell(_may "${SEMSAFE_MODULE_${m}_PUBLIC}" "${SEMSAFE_MODULE_${m}_PRIVATE}")
  _cell(_tp "${SEMSAFE_MODULE_${m}_THIRD_PARTY_PUBLIC}" "${SEMSAFE_MODULE_${m}_THIRD_PARTY_PRIVATE}")
  if(PRINT_TABLE)
    message("| ${m}/ | … | ${_may} | ${_tp} |")
    continue()
  endif()
  set(_hint "(print the rows: cmake -DPRINT_TABLE=ON -P cmake/check_layering.cmake)")
  string(REGEX MATCH "\n\\|[ \t]*`?${m}/?`?[ \t]*\\|[^\n]*" _row "${_text}")
  if(NOT _row MATCHES "^\n\\|[^|]*\\|[^|]*\\|([^|]*)\\|([^|]*)\\|")
    _fail("src/README.md: the layering table has no row | ${m}/ | what lives there | may include | third-party | ${_hint}")
    continue()
  endif()
  string(STRIP "${CMAKE_MATCH_1}" _have_may)
  string(STRIP "${CMAKE_MATCH_2}" _have_tp)
  if(NOT _have_may STREQUAL _may OR NOT _have_tp STREQUAL _tp)
    _fail("src/README.md: the row of ${m}/ says may include \"${_have_may}\", third-party \"${_have_tp}\", "
          "but ${_table} says \"${_may}\", \"${_tp}\" ${_hint}")
  endif()
endforeach()
if(PRINT_TABLE)
  return()
endif()

list(LENGTH SEMSAFE_CORE_MODULES _nmodules)
list(LENGTH _errors _nerrors)
if(_nerrors GREATER 0)
  foreach(e IN LISTS _errors)
    message("layering: ${e}")
  endforeach()
  message(FATAL_ERROR "layering: FAILED, ${_nerrors} violation(s) in ${_nfiles} files of ${_nmodules} core modules")
endif()
message("layering: OK, ${_checked} includes in ${_nfiles} files of ${_nmodules} core modules follow ${_table}")
