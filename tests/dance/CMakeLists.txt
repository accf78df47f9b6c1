find_package(ZLIB REQUIRED)
m2d_test(test_dance SOURCES test_library.cpp test_decode.cpp test_choreography.cpp test_beat_detect.cpp test_motion.cpp test_render.cpp)
# The skeletal side: BVH reading, skeleton operations, library v2, skeletal assembly, metrics.
m2d_test(test_dance_skeletal SOURCES test_bvh.cpp test_skeletal.cpp DEPS ZLIB::ZLIB)
add_dependencies(test_dance_skeletal m2d-library)
# End to end through the tools: a random small model (tools/convert.py), two bundled songs and a
# broken file, about 10 s on two cores.
m2d_test(test_dance_tools SOURCES test_tools.cpp)
add_dependencies(test_dance_tools m2d-infer m2d-eval)
# The numpy detector that cut the demo library against the C++ one, on real motion capture.
add_test(NAME dance_detector_real_motion
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/dance/check_detector.py $<TARGET_FILE:m2d-eval> ${PROJECT_SOURCE_DIR}/tests/data/dance/94_01.bvh.gz)
set_tests_properties(dance_detector_real_motion PROPERTIES LABELS fast TIMEOUT 300)
# Motion outputs on a synthetic humanoid: the BVH and GLB writers; the 3D viewer (headless
# Chromium, a few seconds on a quiet machine).
m2d_test(test_dance_outputs SOURCES test_bvh_write.cpp test_gltf_write.cpp)
m2d_test(test_dance_viewer SOURCES test_viewer.cpp)
add_executable(write_motion_fixture write_motion_fixture.cpp)
target_link_libraries(write_motion_fixture PRIVATE m2d)
set_target_properties(write_motion_fixture PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
# The motion outputs in real clients (tests/dance/clients/real_clients.py): Blender's BVH and
# glTF importers against m2d's forward kinematics, assimp, the Khronos glTF validator. Each
# takes under 15 s; exit 77 (skipped) when the client is not installed.
foreach(client blender-bvh blender-glb assimp gltf-validator)
  add_test(NAME dance_client_${client}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/clients/real_clients.py ${client}
                   $<TARGET_FILE:write_motion_fixture> ${CMAKE_BINARY_DIR}/tests/clients_${client})
  set_tests_properties(dance_client_${client} PROPERTIES LABELS fast TIMEOUT 120 SKIP_RETURN_CODE 77)
endforeach()
# A real motion-capture take (CMU 94_01, tests/data/dance; cgspeed units to metres) through the
# writers and every client: zero-length bones, Z-Y-X channel order in, Z-X-Y out. About 25 s.
add_test(NAME dance_client_cmu_take
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/clients/real_clients.py take
                 $<TARGET_FILE:write_motion_fixture> ${CMAKE_BINARY_DIR}/tests/clients_cmu_take
                 ${PROJECT_SOURCE_DIR}/tests/data/dance/94_01.bvh.gz 0.056444)
set_tests_properties(dance_client_cmu_take PROPERTIES LABELS fast TIMEOUT 120 SKIP_RETURN_CODE 77)
# Thread counts and songs side by side give the same bytes: generated songs, a random small model.
m2d_test(test_dance_threads SOURCES test_threads.cpp)
add_dependencies(test_dance_threads m2d-infer m2d-analyze)
