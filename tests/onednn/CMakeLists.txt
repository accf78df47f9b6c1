# The oneDNN backend. test_backend_option runs in every build (a build without oneDNN must reject
# the backend clearly); test_onednn only in builds configured with -DM2D_WITH_ONEDNN=ON:
#   cmake -S . -B build-dnnl -DM2D_WITH_ONEDNN=ON && cmake --build build-dnnl -j2 --target test_onednn
#   ctest --test-dir build-dnnl -R onednn
m2d_test(test_backend_option SOURCES test_backend_option.cpp)
if(M2D_WITH_ONEDNN)
  m2d_test(test_onednn SOURCES test_onednn_convs.cpp test_onednn_graph.cpp)
endif()
