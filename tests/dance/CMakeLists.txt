find_package(ZLIB REQUIRED)
m2d_test(test_dance SOURCES test_library.cpp test_decode.cpp test_choreography.cpp test_beat_detect.cpp test_motion.cpp test_render.cpp)
# The skeletal side: BVH reading, skeleton operations, library v2, skeletal assembly, metrics.
m2d_test(test_dance_skeletal SOURCES test_bvh.cpp test_skeletal.cpp DEPS ZLIB::ZLIB)
add_dependencies(test_dance_skeletal m2d-library)
# End to end through the tools: a random small model (tools/convert.py), two corpus songs and a
# broken file, about 10 s on two cores.
m2d_test(test_dance_tools SOURCES test_tools.cpp)
add_dependencies(test_dance_tools m2d-infer m2d-eval)
# The numpy detector that cut the demo library against the C++ one, on real motion capture.
add_test(NAME dance_detector_real_motion
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/dance/check_detector.py $<TARGET_FILE:m2d-eval> ${M2D_SHARED_DIR})
set_tests_properties(dance_detector_real_motion PROPERTIES LABELS fast TIMEOUT 300)
