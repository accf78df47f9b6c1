m2d_test(test_common SOURCES test_npy.cpp test_atomic_file.cpp test_cpu_features.cpp test_profile.cpp)
