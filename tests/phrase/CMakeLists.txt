m2d_test(test_phrase SOURCES test_segment.cpp test_phrase_cut.cpp test_phrase_tensor.cpp test_melody.cpp test_song.cpp)
# Melody against the MIDI ground truth (mir_eval as the oracle) and phrase starts against the
# true downbeats on the six MIDI renders.
m2d_test(test_phrase_corpus SOURCES test_phrase_corpus.cpp LABELS slow)
