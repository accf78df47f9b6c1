# zlib inflates the corpus .npz fixtures (test-only dependency; zlib1g-dev).
find_package(ZLIB REQUIRED)
m2d_test(test_audio SOURCES test_synthetic.cpp test_errors.cpp test_formats.cpp npz.cpp DEPS ZLIB::ZLIB)
# Corpus clips against their librosa fixtures: the bundled seven (a few seconds), and every clip of
# the full corpus in test_audio_corpus_corpus (~20 clips, tens of seconds).
m2d_test(test_audio_corpus SOURCES test_corpus.cpp npz.cpp DEPS ZLIB::ZLIB CORPUS)
# Truncated files: read as far as they go, with a warning (files made in the test).
m2d_test(test_audio_truncated SOURCES test_truncated.cpp DEPS PkgConfig::SNDFILE)
# m2d's beat tracker, downbeats, meter and phrases in bars on synthetic songs made in the test.
m2d_test(test_musical_time SOURCES test_musical_time.cpp)
# The beat network against its NumPy twin, on a synthetic drum song made in the test.
add_test(NAME test_beat_net COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_beat_net.py ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
                                    ${PROJECT_SOURCE_DIR})
set_tests_properties(test_beat_net PROPERTIES LABELS fast TIMEOUT 120)
