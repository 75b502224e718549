# The Python module posefree (docs/python.md): python/posefree/*.py over the C++ extension
# posefree._core, assembled in BUILD/python/posefree so that PYTHONPATH=BUILD/python imports it.
#
# Debian's python3-numpy and python3-torch are installed for the system interpreter, so it is the
# one built for and tested with, even where another python3 comes first on PATH (pyenv, a venv):
# configure -DPython3_EXECUTABLE=... for an interpreter of your own that has numpy.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module)
if(Python3_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "The Python module is not built: it needs python3-dev and pybind11-dev (tools/setup.sh)")
  return()
endif()

# The extension links the engine and environment libraries into a shared object.
set_target_properties(posefree_engine posefree_envs PROPERTIES POSITION_INDEPENDENT_CODE ON)
pybind11_add_module(posefree_python MODULE
  src/module.cpp
  src/bind_renderer.cpp
  src/bind_env.cpp
  src/bind_bop.cpp
  src/bind_search.cpp
)
target_link_libraries(posefree_python PRIVATE posefree_envs)
set(package_dir ${CMAKE_BINARY_DIR}/python/posefree)
set_target_properties(posefree_python PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${package_dir})

# The package's Python files beside the extension, copied again whenever one changes.
set(python_sources __init__.py env.py spaces.py)
foreach(file IN LISTS python_sources)
  add_custom_command(OUTPUT ${package_dir}/${file}
                     COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/posefree/${file} ${package_dir}/${file}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/posefree/${file})
  list(APPEND package_files ${package_dir}/${file})
endforeach()
add_custom_target(posefree_python_files ALL DEPENDS ${package_files})
add_dependencies(posefree_python posefree_python_files)

# cmake --install BUILD --prefix P puts the package in P/lib/python3.X/dist-packages: on Debian's
# sys.path for the prefixes /usr/local and /usr (and so for the .deb), PYTHONPATH for others.
set(POSEFREE_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
    CACHE STRING "Where cmake --install puts the posefree package, relative to the prefix")
install(TARGETS posefree_python LIBRARY DESTINATION ${POSEFREE_PYTHON_INSTALL_DIR}/posefree)
foreach(file IN LISTS python_sources)
  install(FILES posefree/${file} DESTINATION ${POSEFREE_PYTHON_INSTALL_DIR}/posefree)
endforeach()

if(BUILD_TESTING)
  set(tests ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set(pytest ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider)
  set(test_env "PYTHONPATH=${CMAKE_BINARY_DIR}/python;POSEFREE_ASSETS=${CMAKE_SOURCE_DIR}/assets;POSEFREE_BINARY=$<TARGET_FILE:posefree>")
  add_test(NAME test_python COMMAND ${pytest} ${tests} --ignore=${tests}/test_ppo_example.py)
  set_tests_properties(test_python PROPERTIES ENVIRONMENT "${test_env};POSEFREE_VALIDATION=1" TIMEOUT 600)
  # The PPO example's test trains for minutes: its own entry, set up like the C++ learning tests
  # (tests/CMakeLists.txt): no validation layers, one torch and one lavapipe thread, and a COST
  # that makes ctest -j start it first rather than leave it running alone at the end.
  add_test(NAME test_python_ppo COMMAND ${pytest} ${tests}/test_ppo_example.py)
  set_tests_properties(test_python_ppo PROPERTIES
                       ENVIRONMENT "${test_env};POSEFREE_VALIDATION=0;LP_NUM_THREADS=1;OMP_NUM_THREADS=1"
                       TIMEOUT 900 COST 200)
endif()
