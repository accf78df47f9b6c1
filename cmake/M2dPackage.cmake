# `make package` (or `cmake --build build --target package`): a Debian package with CPack. It holds
# what `cmake --install` puts under the prefix, laid out for /usr:
#   bin/m2d-*                          every tool (m2d-server finds libm2d.so through $ORIGIN/../lib)
#   lib/libm2d.so*, lib/libm2d.a       the engine; lib/cmake/m2d, lib/pkgconfig/m2d.pc for embedders
#   include/m2d.h, m2d.hpp             the C API
#   lib/python3/dist-packages/m2d*.so  the Python module (Debian's Python path)
#   share/m2d/models/                  demo.m2dw and demo_library/: the tools' and the module's
#                                      default --model / --library (find_bundled_models)
#   share/doc/m2d/                     README, CHANGELOG, the formats, the demo data's licences
# tests/release/package.py builds it into a temporary folder, unpacks it with dpkg-deb -x and
# runs the main job from there.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/m2d/models)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/CHANGELOG.md ${PROJECT_SOURCE_DIR}/docs/formats.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES ${PROJECT_SOURCE_DIR}/models/demo_library/LICENSE.md ${PROJECT_SOURCE_DIR}/models/demo_library/CMU-mocap-terms.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR}/demo_library)

# `make package` builds everything first (Makefile); cpack itself then only installs and packs.
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME m2d)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "m2d maintainers <m2d@invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "music to dance for game characters: audio to choreography (tools, C API, Python module)")
set(CPACK_PACKAGE_FILE_NAME m2d_${PROJECT_VERSION}_amd64)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE amd64)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# The run-time libraries (libsndfile, FFTW, soxr, xxhash, libgomp, libstdc++) from the binaries'
# own dependencies, as Debian's packaging does.
find_program(M2D_DPKG_SHLIBDEPS dpkg-shlibdeps)
if(M2D_DPKG_SHLIBDEPS)
  set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
endif()
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3-numpy")
include(CPack)
