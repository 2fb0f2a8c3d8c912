# Runs a benchmark executable briefly with JSON output and fails unless the JSON parses and
# holds at least one benchmark without an error.
execute_process(COMMAND ${BENCH} --benchmark_min_time=0.001 --benchmark_format=json
                --benchmark_out=${OUT} --benchmark_out_format=json
                RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "benchmark ${BENCH} exited with ${rc}")
endif()
file(READ ${OUT} json)
string(JSON n LENGTH "${json}" benchmarks)
if(n LESS 1)
  message(FATAL_ERROR "no benchmarks in ${OUT}")
endif()
math(EXPR last "${n} - 1")
foreach(i RANGE ${last})
  string(JSON err ERROR_VARIABLE e GET "${json}" benchmarks ${i} error_occurred)
  if(err STREQUAL "ON" OR err STREQUAL "true")
    string(JSON name GET "${json}" benchmarks ${i} name)
    message(FATAL_ERROR "benchmark ${name} reported an error")
  endif()
endforeach()
message(STATUS "${n} benchmark entries OK")
