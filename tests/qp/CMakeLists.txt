# QP solver tests (src/qp): dense active-set, sparse ADMM, cvxopt cross-check, benchmarks.
semsafe_add_test(semsafe_test_qp_dense SOURCES dense_qp_test.cpp LABELS qp)
semsafe_add_test(semsafe_test_qp_sparse SOURCES sparse_qp_test.cpp LABELS qp)
semsafe_add_benchmark(semsafe_bench_qp SOURCES ${PROJECT_SOURCE_DIR}/tests/bench/qp_bench.cpp)
semsafe_add_test(semsafe_test_qp_cvxopt SOURCES cvxopt_test.cpp LABELS qp)

# Live cross-check: regenerates the saved problems, re-solves them with cvxopt and compares with
# tests/data/qp/cvxopt_problems.txt. /usr/bin/python3 explicitly (the first python3 on PATH may
# lack numpy). Exit 77 (cvxopt missing) shows as "skipped"; any other failure fails the test.
find_program(SEMSAFE_SYSTEM_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SEMSAFE_SYSTEM_PYTHON3)
  add_test(NAME semsafe_test_qp_cvxopt_live
           COMMAND ${SEMSAFE_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/cvxopt_crosscheck.py verify
                   ${PROJECT_SOURCE_DIR}/tests/data/qp/cvxopt_problems.txt)
else()
  add_test(NAME semsafe_test_qp_cvxopt_live COMMAND sh -c "echo /usr/bin/python3 not found; exit 77")
endif()
set_tests_properties(semsafe_test_qp_cvxopt_live PROPERTIES LABELS "qp" SKIP_RETURN_CODE 77 TIMEOUT 300)
