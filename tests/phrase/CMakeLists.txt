m2d_test(test_phrase SOURCES test_segment.cpp test_phrase_cut.cpp test_phrase_tensor.cpp test_melody.cpp test_song.cpp)
