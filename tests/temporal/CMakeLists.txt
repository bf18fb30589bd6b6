# The conformance suite every TemporalModel implementation must pass (the installed program
# apps/temporal_conformance), run on each temporal plugin of plugins/CMakeLists.txt's list: one
# ctest entry per plugin, as a plugin's author runs it.
get_property(temporal_plugins GLOBAL PROPERTY TBP_TEMPORAL_PLUGINS)
foreach(name ${temporal_plugins})
  add_dependencies(tbp_temporal_conformance tbp_temporal_${name})
  # The identity baseline repeats the present by design.
  set(extra)
  if(name STREQUAL "identity")
    set(extra --constant-future IdentityTemporalModel)
  endif()
  add_test(NAME tbp_temporal_conformance_${name}
           COMMAND $<TARGET_FILE:tbp_temporal_conformance> --plugin $<TARGET_FILE:tbp_temporal_${name}> ${extra})
  set_tests_properties(tbp_temporal_conformance_${name} PROPERTIES TIMEOUT 300)
endforeach()

# The program itself: refuses to run without a plugin, and on a library that registers no
# temporal model, naming it.
add_test(NAME tbp_temporal_conformance_usage COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/conformance_usage_test.sh
         $<TARGET_FILE:tbp_temporal_conformance> ${CMAKE_BINARY_DIR}/lib)
set_tests_properties(tbp_temporal_conformance_usage PROPERTIES TIMEOUT 120)

# The ablation overlays through the tool.
string(REPLACE ";" "," temporal_plugin_list "${temporal_plugins}")
add_test(NAME tbp_temporal_ablation_configs COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/ablation_configs_test.sh
         $<TARGET_FILE:tbp> ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/ablation_configs_test "${temporal_plugin_list}")
set_tests_properties(tbp_temporal_ablation_configs PROPERTIES TIMEOUT 600)
