# `cmake --install build --prefix P`: the tool, the plugins, the configs and models, and an SDK
# (headers + the CMake package tbp) to build plugins outside this tree:
#
#   P/bin/tbp, P/bin/tbp_temporal_conformance
#   P/lib/libtbp_*.so                   the libraries and the temporal plugins (tbp finds
#                                       plugins next to itself and in ../lib)
#   P/include/tbp/...                   core/, geometry/, model/, data/, eval/, stages/ headers,
#                                       the generated ones (*.pb.h, tbp_build_config.h) and the
#                                       .proto files of proto/ and stages/
#   P/share/tbp/configs, P/share/tbp/models
#   P/lib/cmake/tbp/tbpConfig.cmake     find_package(tbp): tbp::core, tbp::stages,
#                                       tbp_add_plugin() (alias tbp_add_temporal_plugin())
# lib/, not the platform's lib64 or lib/<triplet>: the installed binaries find their libraries
# and plugins through $ORIGIN/../lib.
set(CMAKE_INSTALL_LIBDIR lib)
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# Every shared library of the build outside tests/ and bench/ (tbp links them all), except the
# ones marked TBP_NOT_INSTALLED (the demo and test nodes, stages/demo/).
function(tbp_collect_libraries dir out_var)
  set(found ${${out_var}})
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  foreach(t ${targets})
    get_target_property(type ${t} TYPE)
    get_target_property(not_installed ${t} TBP_NOT_INSTALLED)
    if(type STREQUAL "SHARED_LIBRARY" AND t MATCHES "^tbp_" AND NOT not_installed)
      list(APPEND found ${t})
    endif()
  endforeach()
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub ${subdirs})
    file(RELATIVE_PATH rel ${CMAKE_SOURCE_DIR} ${sub})
    if(NOT rel MATCHES "^(tests|bench)(/|$)")
      tbp_collect_libraries(${sub} found)
    endif()
  endforeach()
  set(${out_var} ${found} PARENT_SCOPE)
endfunction()

set(tbp_installed_libraries)
tbp_collect_libraries(${CMAKE_SOURCE_DIR} tbp_installed_libraries)
get_property(tbp_temporal_plugins GLOBAL PROPERTY TBP_TEMPORAL_PLUGINS)
set(tbp_installed_plugins)
foreach(name ${tbp_temporal_plugins})
  list(APPEND tbp_installed_plugins tbp_temporal_${name})
endforeach()

install(TARGETS tbp tbp_temporal_conformance RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS ${tbp_installed_libraries} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS ${tbp_installed_plugins} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})

foreach(part core geometry model data eval stages)
  install(DIRECTORY ${CMAKE_SOURCE_DIR}/${part} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tbp
          FILES_MATCHING PATTERN "*.h" PATTERN "demo" EXCLUDE)
endforeach()
# The .proto files beside their generated headers, so a plugin's options can import tbp's
# messages (e.g. tbp.ModelInitOptions) as the tree does.
foreach(part proto stages)
  install(DIRECTORY ${CMAKE_SOURCE_DIR}/${part} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tbp
          FILES_MATCHING PATTERN "*.proto" PATTERN "demo" EXCLUDE)
endforeach()
install(DIRECTORY ${CMAKE_BINARY_DIR}/gen/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tbp
        FILES_MATCHING PATTERN "*.h" PATTERN "demo" EXCLUDE)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/configs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/tbp/configs)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/tbp/models)
install(FILES ${CMAKE_SOURCE_DIR}/LICENSE DESTINATION ${CMAKE_INSTALL_DATADIR}/tbp)

string(REPLACE ";" " " TBP_INSTALLED_LIBRARY_NAMES "${tbp_installed_libraries}")
configure_package_config_file(${CMAKE_SOURCE_DIR}/cmake/tbpConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/package/tbpConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tbp
                              PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_LIBDIR CMAKE_INSTALL_DATADIR
                                        CMAKE_INSTALL_BINDIR)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/package/tbpConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY ExactVersion)
install(FILES ${CMAKE_BINARY_DIR}/package/tbpConfig.cmake ${CMAKE_BINARY_DIR}/package/tbpConfigVersion.cmake
              ${CMAKE_SOURCE_DIR}/cmake/TbpPlugin.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tbp)
