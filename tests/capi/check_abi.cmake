cmake_minimum_required(VERSION 3.25)
# abidiff of the library against the committed baseline capi/semsafe.abi.
# abidiff exit code bits: 1 error, 2 usage error, 4 ABI change, 8 incompatible ABI change.
# A compatible change (4 alone, e.g. an added function) passes with a note asking for a baseline
# update; an incompatible one (8) fails. With -DUPDATE=ON the baseline is rewritten instead.
set(_dw ${ABIDW} --no-corpus-path --no-show-locs --no-comp-dir-path --suppressions ${CMAKE_CURRENT_LIST_DIR}/abi_public_only.suppr)
if(UPDATE)
  execute_process(COMMAND ${_dw} --out-file ${BASELINE} ${LIB} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "abidw failed (${rc})")
  endif()
  message(STATUS "ABI baseline written to ${BASELINE}; commit it with the change that needed it")
  return()
endif()
if(NOT EXISTS ${BASELINE})
  message(FATAL_ERROR "no ABI baseline ${BASELINE}: build the target semsafe_update_abi_baseline")
endif()
execute_process(COMMAND ${_dw} --out-file ${CURRENT} ${LIB} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "abidw failed (${rc})")
endif()
execute_process(COMMAND ${ABIDIFF} --no-show-locs
                        ${BASELINE} ${CURRENT} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
math(EXPR failed "${rc} & 3")
math(EXPR incompatible "${rc} & 8")
math(EXPR changed "${rc} & 4")
if(failed)
  message(FATAL_ERROR "abidiff failed (${rc}):\n${out}\n${err}")
endif()
# abidiff sets bit 8 only for removed symbols; a changed layout or signature sets bit 4. Only
# added functions/variables pass. Appending a field to a struct_size-versioned struct is compatible
# by our conventions, but abidiff cannot tell it from a layout break (its has_data_member_inserted_at
# suppression also hid a changed member type in a trial), so it fails here too and is recorded by a
# deliberate, reviewed baseline update.
set(only_additions TRUE)
if(changed AND NOT (out MATCHES "Functions changes summary: 0 Removed, 0 Changed" AND
                    out MATCHES "Variables changes summary: 0 Removed, 0 Changed"))
  set(only_additions FALSE)
endif()
if(incompatible OR NOT only_additions)
  message(FATAL_ERROR "INCOMPATIBLE ABI change against capi/semsafe.abi:\n${out}\n"
                      "Restore compatibility (append fields to versioned structs, add functions instead of changing "
                      "them), or make the break deliberate: bump SEMSAFE_ABI_VERSION and the SONAME and update the "
                      "baseline (capi/README.md).")
endif()
if(changed)
  message(STATUS "compatible ABI additions against the baseline:\n${out}\n"
                 "record them with the target semsafe_update_abi_baseline")
else()
  message(STATUS "ABI identical to capi/semsafe.abi")
endif()
