# Hostile input against the commands (tests/hostile/hostile_test.sh).
add_test(NAME tbp_hostile COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hostile_test.sh $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR}
                                   ${CMAKE_BINARY_DIR}/hostile_test)
set_tests_properties(tbp_hostile PROPERTIES TIMEOUT 600 ENVIRONMENT "OPENBLAS_CORETYPE=Haswell")
