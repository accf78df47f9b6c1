# Dance library, sequence decoding, motion assembly, dance-beat evaluation, choreography JSON.
# zlib: gzip BVH input (dance/bvh_read.cpp); Eigen: the rest-pose alignment of a retarget.
find_package(ZLIB REQUIRED)
m2d_module(dance DEPS m2d_nets m2d_phrase m2d_common ZLIB::ZLIB Eigen3::Eigen)
# The 3D viewer's page template and three.js, compiled in (dance/viewer.cpp).
foreach(embed viewer/viewer.html:m2d_viewer_template viewer/third_party/three/three.min.js:m2d_viewer_three)
  string(REPLACE ":" ";" parts ${embed})
  list(GET parts 0 src)
  list(GET parts 1 symbol)
  add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/${symbol}.cpp
                     COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/${src} -DDST=${CMAKE_CURRENT_BINARY_DIR}/${symbol}.cpp
                             -DSYMBOL=${symbol} -P ${PROJECT_SOURCE_DIR}/cmake/M2dEmbed.cmake
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${src} ${PROJECT_SOURCE_DIR}/cmake/M2dEmbed.cmake VERBATIM)
  target_sources(m2d_dance PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/${symbol}.cpp)
endforeach()
