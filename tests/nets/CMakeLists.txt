m2d_test(test_nets SOURCES test_reference_kernels.cpp test_bn_fold.cpp test_model.cpp test_team_barrier.cpp)
# Load options and weight storage (issue 8): what is loaded and kept never changes a result.
m2d_test(test_footprint SOURCES test_footprint.cpp)

# The graph against the PyTorch oracle (tools/parity.py): random models, max relative error per
# output <= 1e-4 and the same top-1 dance phrase. The paper configuration takes ~10 s per phrase
# on the reference kernels: slow.
set(M2D_PARITY ${PROJECT_SOURCE_DIR}/tools/parity.py)
foreach(seed 1 2)
  foreach(batch 1 3)
    add_test(NAME parity_small_s${seed}_b${batch}
             COMMAND /usr/bin/python3 ${M2D_PARITY} --config small --seed ${seed} --batch ${batch}
                     --bin $<TARGET_FILE:m2d-infer>)
    set_tests_properties(parity_small_s${seed}_b${batch} PROPERTIES LABELS fast TIMEOUT 300)
  endforeach()
endforeach()
add_test(NAME parity_small_s3_b3_threads2
         COMMAND /usr/bin/python3 ${M2D_PARITY} --config small --seed 3 --batch 3 --threads 2
                 --bin $<TARGET_FILE:m2d-infer>)
set_tests_properties(parity_small_s3_b3_threads2 PROPERTIES LABELS fast TIMEOUT 300)
# The header flags: no Res-Att shortcut, only some decoders, none.
add_test(NAME parity_small_no_shortcut_melody_only
         COMMAND /usr/bin/python3 ${M2D_PARITY} --config small --seed 4 --batch 2 --resatt-shortcut 0
                 --decoders melody --bin $<TARGET_FILE:m2d-infer>)
add_test(NAME parity_small_no_decoders
         COMMAND /usr/bin/python3 ${M2D_PARITY} --config small --seed 5 --batch 2 --decoders none
                 --bin $<TARGET_FILE:m2d-infer>)
set_tests_properties(parity_small_no_shortcut_melody_only parity_small_no_decoders PROPERTIES LABELS fast TIMEOUT 300)
add_test(NAME parity_paper_s1_b1
         COMMAND /usr/bin/python3 ${M2D_PARITY} --config paper --seed 1 --batch 1 --bin $<TARGET_FILE:m2d-infer>)
set_tests_properties(parity_paper_s1_b1 PROPERTIES LABELS slow TIMEOUT 900)

# m2d-infer refuses bad input with a message that names it.
add_test(NAME infer_missing_model
         COMMAND m2d-infer --model ${CMAKE_CURRENT_BINARY_DIR}/no-such-model.m2dw --input-tensor x.npy --output-dir out)
set_tests_properties(infer_missing_model PROPERTIES LABELS fast
                     PASS_REGULAR_EXPRESSION "^m2d-infer: [^\n]*no-such-model\\.m2dw")

# The oracle's paper-configuration parameter counts are SPEC §2's check figures.
add_test(NAME torch_oracle_parameter_counts COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/m2d_torch.py)
set_tests_properties(torch_oracle_parameter_counts PROPERTIES LABELS fast TIMEOUT 120)

# fp16 / bf16 storage: the loader's conversion, against PyTorch on the same rounded weights.
foreach(dtype f16 bf16)
  add_test(NAME parity_small_${dtype}
           COMMAND /usr/bin/python3 ${M2D_PARITY} --config small --seed 6 --batch 2 --dtype ${dtype}
                   --bin $<TARGET_FILE:m2d-infer>)
  set_tests_properties(parity_small_${dtype} PROPERTIES LABELS fast TIMEOUT 300)
endforeach()
