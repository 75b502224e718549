# cmake --install BUILD --prefix P (docs/install.md): the executable in P/bin, the shipped assets
# (toy figure, training configurations, policies) in P/share/posefree where the executable finds
# them by name, the engine's, environment's and trainer's libraries and headers with a CMake
# package (find_package(posefree)) for C++ users, and the Python module (python/CMakeLists.txt).
# CPack makes a Debian package of the same files: cpack --config BUILD/CPackConfig.cmake -G DEB.
include(CMakePackageConfigHelpers)

install(TARGETS posefree RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY assets/ DESTINATION ${CMAKE_INSTALL_DATADIR}/posefree)

set_target_properties(posefree_engine PROPERTIES EXPORT_NAME engine)
set_target_properties(posefree_envs PROPERTIES EXPORT_NAME envs)
set_target_properties(posefree_rl PROPERTIES EXPORT_NAME rl)
set_target_properties(posefree_train PROPERTIES EXPORT_NAME train)
install(TARGETS posefree_engine posefree_envs posefree_rl posefree_train EXPORT posefreeTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(dir engine envs train)
  install(DIRECTORY ${dir}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/posefree/${dir} FILES_MATCHING PATTERN "*.h")
endforeach()
install(FILES shaders/gpu_layouts.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/posefree/shaders)

set(config_dir ${CMAKE_INSTALL_LIBDIR}/cmake/posefree)
install(EXPORT posefreeTargets NAMESPACE posefree:: DESTINATION ${config_dir})
set(POSEFREE_INSTALL_ASSETS_DIR ${CMAKE_INSTALL_DATADIR}/posefree)
configure_package_config_file(cmake/posefreeConfig.cmake.in ${CMAKE_BINARY_DIR}/posefreeConfig.cmake
                              INSTALL_DESTINATION ${config_dir} PATH_VARS POSEFREE_INSTALL_ASSETS_DIR)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/posefreeConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/posefreeConfig.cmake ${CMAKE_BINARY_DIR}/posefreeConfigVersion.cmake
        DESTINATION ${config_dir})

# The Debian package: /usr, its dependencies from the executable's and module's shared libraries.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME posefree)
set(CPACK_PACKAGE_CONTACT "posefree developers <posefree@users.noreply.github.com>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "6D object pose refinement with reinforcement learning from 2D masks")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS libvulkan1)  # loaded at run time, so no shared-library dependency
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# The Vulkan loader finds a driver at run time: Mesa's (lavapipe on any CPU) unless a GPU's is there.
# The Python module imports numpy.
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "mesa-vulkan-drivers, python3-numpy")
include(CPack)
