# QP solver tests (src/qp): dense active-set, sparse ADMM, cvxopt cross-check, benchmarks.
semsafe_add_test(semsafe_test_qp_dense SOURCES dense_qp_test.cpp LABELS qp)
semsafe_add_test(semsafe_test_qp_sparse SOURCES sparse_qp_test.cpp LABELS qp)
semsafe_add_benchmark(semsafe_bench_qp SOURCES ${PROJECT_SOURCE_DIR}/tests/bench/qp_bench.cpp)
