# The shipped models' outputs on a fixed world, against tests/pinned/expected/ (docs/testing.md;
# scripts/pin_outputs.sh re-pins them).
add_test(NAME tbp_pinned_outputs COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/pinned_outputs_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/pinned_outputs_test)
set_tests_properties(tbp_pinned_outputs PROPERTIES TIMEOUT 600 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
