# libFuzzer harnesses of posefree's parsers (docs/reliability.md, "Fuzzing"). Two builds:
#  - POSEFREE_FUZZ=ON (clang; tools/fuzz.sh): each harness is a libFuzzer binary and everything
#    is instrumented with AddressSanitizer and UndefinedBehaviorSanitizer (top-level CMakeLists).
#  - the normal build: each harness is linked with replay_main.cpp instead, and ctest replays its
#    seed corpus (corpus/NAME) and the inputs of its past findings (regressions/NAME) through it.

# Compiled once for every harness.
add_library(posefree_fuzz_input OBJECT fuzz_input.cpp)
target_include_directories(posefree_fuzz_input PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(posefree_fuzz_input PRIVATE spdlog::spdlog)
if(NOT POSEFREE_FUZZ)
  add_library(posefree_fuzz_replay OBJECT replay_main.cpp)
  target_include_directories(posefree_fuzz_replay PRIVATE ${CMAKE_SOURCE_DIR})
endif()

# posefree_fuzz_target(NAME SOURCE LIBRARY [DEFINE D] [EXTRA_CORPUS FOLDER...]): NAME from
# SOURCE, linked with LIBRARY, compiled with the preprocessor definition D (choosing the format);
# its seeds are corpus/NAME and the EXTRA_CORPUS folders (files the project ships anyway).
function(posefree_fuzz_target name source library)
  cmake_parse_arguments(PARSE_ARGV 3 arg "" "DEFINE" "EXTRA_CORPUS")
  add_executable(${name} ${source} $<TARGET_OBJECTS:posefree_fuzz_input>)
  target_link_libraries(${name} PRIVATE ${library} spdlog::spdlog)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR})
  if(arg_DEFINE)
    target_compile_definitions(${name} PRIVATE ${arg_DEFINE})
  endif()
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${arg_EXTRA_CORPUS})
  set_property(TARGET ${name} PROPERTY POSEFREE_CORPUS "${corpus}")
  if(POSEFREE_FUZZ)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    target_sources(${name} PRIVATE $<TARGET_OBJECTS:posefree_fuzz_replay>)
    add_test(NAME replay_${name}
             COMMAND ${name} ${corpus} --optional ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
    set_tests_properties(replay_${name} PROPERTIES LABELS fuzz_replay TIMEOUT 300)
    posefree_torch_free_test(replay_${name} ${name} ${library})
  endif()
  set_property(GLOBAL APPEND PROPERTY POSEFREE_FUZZ_TARGETS ${name})
endfunction()

foreach(format ply obj stl gltf glb)
  posefree_fuzz_target(fuzz_mesh_${format} fuzz_mesh.cpp posefree_engine DEFINE FUZZ_MESH_EXTENSION=".${format}")
endforeach()
posefree_fuzz_target(fuzz_png fuzz_png.cpp posefree_engine)
posefree_fuzz_target(fuzz_poses_json fuzz_poses_json.cpp posefree_engine)
target_sources(fuzz_poses_json PRIVATE ${CMAKE_SOURCE_DIR}/tools/poses_file.cpp)
target_link_libraries(fuzz_poses_json PRIVATE nlohmann_json::nlohmann_json)
foreach(file scene_gt scene_gt_info scene_camera)
  posefree_fuzz_target(fuzz_bop_${file} fuzz_bop_json.cpp posefree_envs DEFINE FUZZ_BOP_FILE="test/000001/${file}.json")
endforeach()
posefree_fuzz_target(fuzz_bop_camera fuzz_bop_json.cpp posefree_envs DEFINE FUZZ_BOP_FILE="camera.json")
posefree_fuzz_target(fuzz_bop_models_info fuzz_bop_json.cpp posefree_envs DEFINE FUZZ_BOP_FILE="models/models_info.json")
posefree_fuzz_target(fuzz_results_csv fuzz_results_csv.cpp posefree_envs)
posefree_fuzz_target(fuzz_train_config fuzz_train_config.cpp posefree_rl
                     EXTRA_CORPUS ${CMAKE_SOURCE_DIR}/assets/policies)
# LibTorch 1.13's headers do not compile with clang 14 in C++20 (c10::IValue is incomplete where
# std::vector's now-constexpr members need it), so under POSEFREE_FUZZ the checkpoint harness is
# left out; the normal build (GCC) replays its corpus like the others (docs/reliability.md).
if(NOT POSEFREE_FUZZ)
  posefree_fuzz_target(fuzz_checkpoint fuzz_checkpoint.cpp posefree_train)
  target_link_libraries(fuzz_checkpoint PRIVATE ${TORCH_LIBRARIES})
endif()

get_property(fuzz_targets GLOBAL PROPERTY POSEFREE_FUZZ_TARGETS)
add_custom_target(fuzz_targets DEPENDS ${fuzz_targets})
# tools/fuzz.sh reads the list of targets and their seed folders from here.
set(manifest "")
foreach(name ${fuzz_targets})
  get_property(corpus TARGET ${name} PROPERTY POSEFREE_CORPUS)
  string(REPLACE ";" " " corpus "${corpus}")
  string(APPEND manifest "${name} ${corpus}\n")
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/fuzz_targets.txt "${manifest}")

posefree_scale_test_timeouts()
