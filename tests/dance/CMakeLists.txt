m2d_test(test_dance SOURCES test_library.cpp test_decode.cpp test_choreography.cpp test_beat_detect.cpp test_motion.cpp test_render.cpp)
