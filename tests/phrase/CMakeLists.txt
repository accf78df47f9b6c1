m2d_test(test_phrase SOURCES test_segment.cpp test_phrase_cut.cpp test_phrase_tensor.cpp test_melody.cpp test_song.cpp)
# Melody against the MIDI ground truth (mir_eval as the oracle) and phrase starts against the
# true downbeats: the bundled clips, and the six MIDI renders of the full corpus (_corpus).
m2d_test(test_phrase_corpus SOURCES test_phrase_corpus.cpp LABELS slow CORPUS)
