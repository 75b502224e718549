cmake_minimum_required(VERSION 3.25)
project(posefree VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)

# Every dependency is a Debian 12 package; tools/setup.sh installs them.
find_package(Vulkan REQUIRED)
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)
find_package(glm REQUIRED)
find_package(assimp REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(meshoptimizer REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)  # CRC-32 of checkpoint entries (train/archive_integrity.h)
find_package(Threads REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Torch REQUIRED)  # Debian's libtorch-dev (CPU)
# LibTorch's distributed engine (c10d over Gloo, train/distributed.h) includes Gloo's headers.
find_path(GLOO_INCLUDE_DIR gloo/algorithm.h)
if(NOT GLOO_INCLUDE_DIR)
  message(FATAL_ERROR "Gloo's headers are missing: install libgloo-dev (tools/setup.sh does)")
endif()
find_package(PkgConfig REQUIRED)
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)  # libplplot-dev: the tools' charts

add_compile_options(-Wall -Wextra -Wno-missing-field-initializers)

# The fuzz build (tools/fuzz.sh; tests/fuzz/CMakeLists.txt): every target instrumented for
# libFuzzer, AddressSanitizer and UndefinedBehaviorSanitizer. Clang only.
option(POSEFREE_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang)" OFF)
if(POSEFREE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "POSEFREE_FUZZ needs clang: configure with -DCMAKE_CXX_COMPILER=clang++ "
                        "(tools/fuzz.sh does)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()
# The sanitizer builds (tools/test.sh --sanitize / --tsan, docs/reliability.md): the whole
# project and its tests instrumented, either with AddressSanitizer + UndefinedBehaviorSanitizer
# ("address") or with ThreadSanitizer ("thread"). -O1 keeps the stacks readable and the suite
# fast enough; the libraries (LibTorch, Mesa, assimp) are not instrumented.
set(POSEFREE_SANITIZE "" CACHE STRING "Sanitizers for the whole build: empty, address (ASan + UBSan) or thread (TSan)")
set_property(CACHE POSEFREE_SANITIZE PROPERTY STRINGS "" address thread)
if(POSEFREE_SANITIZE STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -O1 -g1)
  add_link_options(-fsanitize=address,undefined)
elseif(POSEFREE_SANITIZE STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -O1 -g1)
  add_link_options(-fsanitize=thread)
elseif(NOT POSEFREE_SANITIZE STREQUAL "")
  message(FATAL_ERROR "POSEFREE_SANITIZE is '${POSEFREE_SANITIZE}': expected empty, address or thread")
endif()
# posefree_scale_test_timeouts(): called at the end of a folder's tests; sanitized code runs
# several times slower, so its tests get four times their timeouts.
function(posefree_scale_test_timeouts)
  if(NOT POSEFREE_SANITIZE)
    return()
  endif()
  get_directory_property(tests TESTS)
  foreach(test IN LISTS tests)
    get_test_property(${test} TIMEOUT timeout)
    if(timeout)
      math(EXPR timeout "${timeout} * 4")
      set_tests_properties(${test} PROPERTIES TIMEOUT ${timeout})
    endif()
  endforeach()
endfunction()
if(POSEFREE_SANITIZE AND POSEFREE_FUZZ)
  message(FATAL_ERROR "POSEFREE_FUZZ already builds with ASan and UBSan: leave POSEFREE_SANITIZE empty")
endif()
if(POSEFREE_SANITIZE)
  # Libraries stay loaded to the end, so that leak reports name them (the file says why).
  add_library(posefree_keep_libraries OBJECT tests/sanitizers/keep_libraries.cpp)
  link_libraries(posefree_keep_libraries)
  add_link_options(-Wl,--export-dynamic-symbol=dlclose)
endif()
# GCC 12 warns falsely on "literal" + std::string at -O2 (GCC bug 105651).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-restrict)
endif()

add_subdirectory(shaders)
add_subdirectory(engine)
add_subdirectory(envs)
add_subdirectory(train)
add_subdirectory(tools)

include(CTest)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(BUILD_TESTING OR POSEFREE_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
# The Python module (python/, docs/python.md), when pybind11 and python3-dev are there. Not in the
# instrumented builds: an extension would need the sanitizer runtimes preloaded into python3.
option(POSEFREE_PYTHON "Build the Python module posefree (python/)" ON)
if(POSEFREE_PYTHON AND NOT POSEFREE_SANITIZE AND NOT POSEFREE_FUZZ)
  add_subdirectory(python)
endif()
# Installing and packaging (docs/install.md); not the instrumented builds, which are for testing.
if(NOT POSEFREE_SANITIZE AND NOT POSEFREE_FUZZ)
  include(cmake/install.cmake)
endif()
