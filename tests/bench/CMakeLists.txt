# m2d-bench's graph server (bench/bench_serve.h), which bench/compare.py drives: the protocol and
# its errors, on the in-memory random paper model.
m2d_test(test_bench_serve
         SOURCES test_bench_serve.cpp ${PROJECT_SOURCE_DIR}/bench/bench_graph.cpp ${PROJECT_SOURCE_DIR}/bench/bench_serve.cpp
         DEPS nlohmann_json::nlohmann_json)
if(M2D_WITH_OPENMP)
  target_link_libraries(test_bench_serve PRIVATE OpenMP::OpenMP_CXX)
endif()
