m2d_test(test_dance SOURCES test_library.cpp test_decode.cpp test_choreography.cpp test_beat_detect.cpp test_motion.cpp test_render.cpp)
# End to end through the tools: a random small model (tools/convert.py), two corpus songs and a
# broken file, about 10 s on two cores.
m2d_test(test_dance_tools SOURCES test_tools.cpp)
add_dependencies(test_dance_tools m2d-infer m2d-eval)
