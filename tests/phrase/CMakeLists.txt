m2d_test(test_phrase SOURCES test_segment.cpp)
