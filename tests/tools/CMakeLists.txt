# The Python tools under scripts/ (results tables, the motion-headroom oracle, the traffic's
# predictability, the training curves, the layout's include rules, the references check), with
# Debian's /usr/bin/python3, numpy and matplotlib (scripts/setup.sh installs them).
foreach(tool results_table motion_headroom motion_predictability plot_training layout references)
  add_test(NAME tbp_tool_${tool} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${tool}_test.py)
  set_tests_properties(tbp_tool_${tool} PROPERTIES TIMEOUT 120)
endforeach()

# The tree is formatted with .clang-format (scripts/format.sh applies it).
add_test(NAME tbp_format COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/format.sh --check)
set_tests_properties(tbp_format PROPERTIES TIMEOUT 300)
