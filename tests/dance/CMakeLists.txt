m2d_test(test_dance SOURCES test_library.cpp test_decode.cpp test_choreography.cpp test_beat_detect.cpp test_motion.cpp test_render.cpp)
# End to end through the tools (analysis of two corpus songs, a random small model).
m2d_test(test_dance_tools SOURCES test_tools.cpp LABELS slow)
add_dependencies(test_dance_tools m2d-infer m2d-eval)
