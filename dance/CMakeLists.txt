# Dance library, sequence decoding, motion assembly, dance-beat evaluation, choreography JSON.
m2d_module(dance DEPS m2d_nets m2d_phrase m2d_common)
