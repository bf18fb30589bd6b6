# `tbp eval` end to end (post-processing, labels and metrics in one graph) against the
# independent `tbp labels` + `tbp metrics` path.
add_test(NAME tbp_eval_command COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/eval_command_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/eval_command_test)
set_tests_properties(tbp_eval_command PROPERTIES TIMEOUT 600)
# executor.deterministic: byte-identical outputs for any max_in_flight.
add_test(NAME tbp_determinism COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/determinism_test.sh $<TARGET_FILE:tbp>
                                      ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/determinism_test)
set_tests_properties(tbp_determinism PROPERTIES TIMEOUT 300 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
