# One test executable per unit, named after it. Vulkan tests run with validation layers on and
# fail on any validation message (tests/vk_test_env.h). The LM-O sample (LINEMOD meshes and
# frames) comes from POSEFREE_LMO_DIR (the environment variable of that name overrides it when a
# test runs). Without it, the tests of the renderer, the environment and the search refiner run
# on the shipped toy figure and a small synthetic dataset of it that each test binary writes
# (tests/test_data.h); only the tests of LM-O's own facts are skipped, naming tools/get_data.sh
# lmo (tests/lmo_data.h). tools/test.sh prints how many test cases ran.
set(POSEFREE_LMO_DIR "${CMAKE_SOURCE_DIR}/../shared/data/lmo" CACHE PATH "LM-O sample in BOP format")
# The shipped policy files, assets/policies/NAME.pt (assets/policies/README.md); a missing one (a
# folder of your own that lacks it) is skipped.
set(POSEFREE_POLICY_DIR "${CMAKE_SOURCE_DIR}/assets/policies" CACHE PATH "Policy files refine is tested with (assets/policies)")

# posefree_unit_test(NAME LIBRARY [ARGS...]): NAME.cpp linked with LIBRARY, GoogleTest and the JSON
# and glTF libraries some tests use to write their own inputs; ARGS go to the test's command line.
function(posefree_unit_test name library)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${library} nlohmann_json::nlohmann_json TinyGLTF::TinyGLTF
                                        GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    POSEFREE_LMO_DIR="${POSEFREE_LMO_DIR}" POSEFREE_ASSETS_DIR="${CMAKE_SOURCE_DIR}/assets")
  add_test(NAME ${name} COMMAND ${name} ${ARGN})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 900)
  posefree_torch_free_test(${name} ${name} ${library})
endfunction()

# Tests of code without LibTorch are labelled torch_free and their executables gathered in the
# target torch_free_tests: the ThreadSanitizer run (tools/test.sh --tsan) builds and runs those
# only, since LibTorch's thread pool (libgomp) cannot be checked by TSan.
add_custom_target(torch_free_tests)
# posefree_torch_free_test(TEST TARGET LIBRARY): labels TEST unless LIBRARY is posefree_train.
function(posefree_torch_free_test test target library)
  if(NOT library STREQUAL "posefree_train")
    set_property(TEST ${test} APPEND PROPERTY LABELS torch_free)
    add_dependencies(torch_free_tests ${target})
  endif()
endfunction()

foreach(name test_geometry test_parallel_for test_mask_stats test_mesh test_ply_file test_mesh_lod test_cpu_raster test_image_io
             test_vk_context test_batch_renderer test_mask_reducer test_image_export
             test_silhouette_stats test_silhouette_order)
  posefree_unit_test(${name} posefree_engine)
endforeach()

foreach(name test_bop_dataset test_bop_results test_pose_noise test_pose_update test_reward
             test_zoom test_synth test_observation test_mask_scorer test_episode_source
             test_batch_env test_search_refiner test_pose_metrics test_instance_masks test_vsd
             test_detections test_detection_targets)
  posefree_unit_test(${name} posefree_envs)
endforeach()

# The trainer: the torch-free maths (fast to build) and the LibTorch parts.
foreach(name test_returns test_replay test_train_config test_teacher test_archive_integrity test_metrics_log)
  posefree_unit_test(${name} posefree_rl)
endforeach()
# The learning smoke tests run as their own entries: minutes of real training each, without
# validation layers (they would slow its rendering down; every other Vulkan test runs with them),
# one LibTorch and one lavapipe thread each: ctest -j2 runs them side by side, and two threads of
# each on 2 cores made them up to twice as slow (docs/training.md).
set(POSEFREE_LEARNING_TEST "TrainerTest.ShortRunBeatsTheNoOpPolicyOnHeldOutPoses")
set(POSEFREE_LEARNING_OBJECTS_TEST "TrainerTest.ClassAgnosticImitationBeatsTheNoOpPolicyOnHeldOutPoses")
posefree_unit_test(test_train posefree_train
                   --gtest_filter=-${POSEFREE_LEARNING_TEST}:${POSEFREE_LEARNING_OBJECTS_TEST})
target_link_libraries(test_train PRIVATE ${TORCH_LIBRARIES})
# Data-parallel training's primitives across two real processes on loopback (127.0.0.1).
posefree_unit_test(test_distributed posefree_train)
target_link_libraries(test_distributed PRIVATE ${TORCH_LIBRARIES})
add_test(NAME test_train_learns COMMAND test_train --gtest_filter=${POSEFREE_LEARNING_TEST})
add_test(NAME test_train_learns_objects COMMAND test_train --gtest_filter=${POSEFREE_LEARNING_OBJECTS_TEST})
set_tests_properties(test_train_learns test_train_learns_objects PROPERTIES
                     ENVIRONMENT "POSEFREE_VALIDATION=0;LP_NUM_THREADS=1" TIMEOUT 900)

# The command-line tools, end to end.
add_test(NAME test_cli_render
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_render.sh $<TARGET_FILE:posefree>
                 ${CMAKE_SOURCE_DIR}/assets)
set_tests_properties(test_cli_render PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 300)
# Installing, building a C++ program against the installed package and the Debian package; not
# in the instrumented builds, whose static libraries need the sanitizer runtimes to link against.
if(NOT POSEFREE_SANITIZE)
  add_test(NAME test_install
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_install.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR}
                   $<IF:$<TARGET_EXISTS:posefree_python>,1,0>)
  set_tests_properties(test_install PROPERTIES TIMEOUT 300)
endif()
add_test(NAME test_cli_refine
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_refine.sh $<TARGET_FILE:posefree>
                 ${POSEFREE_LMO_DIR} ${POSEFREE_POLICY_DIR})
set_tests_properties(test_cli_refine PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 600
                     SKIP_RETURN_CODE 77)  # exit 77: no LM-O sample
# No LM-O needed: a synthetic dataset with and without its ground truth.
add_test(NAME test_cli_refine_without_gt
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_refine_without_gt.sh $<TARGET_FILE:posefree>
                 ${CMAKE_SOURCE_DIR}/assets/toy_figure.ply ${POSEFREE_POLICY_DIR})
set_tests_properties(test_cli_refine_without_gt PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 300)
add_test(NAME test_cli_refine_detections
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_refine_detections.sh $<TARGET_FILE:posefree>
                 ${CMAKE_SOURCE_DIR}/assets/toy_figure.ply)
set_tests_properties(test_cli_refine_detections PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 300)
add_test(NAME test_cli_refine_ranks
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_refine_ranks.sh $<TARGET_FILE:posefree>
                 ${CMAKE_SOURCE_DIR}/assets/toy_figure.ply)
set_tests_properties(test_cli_refine_ranks PROPERTIES TIMEOUT 300)
add_test(NAME test_cli_eval_vsd
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_eval_vsd.sh $<TARGET_FILE:posefree>
                 ${CMAKE_SOURCE_DIR}/assets/toy_figure.ply)
set_tests_properties(test_cli_eval_vsd PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 300)
add_test(NAME test_cli_train
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_train.sh $<TARGET_FILE:posefree>)
set_tests_properties(test_cli_train PROPERTIES TIMEOUT 600)
add_test(NAME test_cli_train_distributed
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_train_distributed.sh $<TARGET_FILE:posefree>)
set_tests_properties(test_cli_train_distributed PROPERTIES TIMEOUT 600)
# Crash safety: two kill -9 trials (one at a random moment, one during a checkpoint write) each
# run; tools/kill_test.sh 20 is the full check.
add_test(NAME test_kill_resume
         COMMAND bash ${CMAKE_SOURCE_DIR}/tools/kill_test.sh 2 $<TARGET_FILE:posefree> train)
set_tests_properties(test_kill_resume PROPERTIES TIMEOUT 300)
# The same for posefree refine: one kill at a random moment, one right after a batch is recorded.
add_test(NAME test_kill_resume_refine
         COMMAND bash ${CMAKE_SOURCE_DIR}/tools/kill_test.sh 2 $<TARGET_FILE:posefree> refine)
set_tests_properties(test_kill_resume_refine PROPERTIES TIMEOUT 300)

# The CPU drawing of posefree viz (tools/overlay.cpp belongs to the executable, not a library).
add_executable(test_overlay test_overlay.cpp ${CMAKE_SOURCE_DIR}/tools/overlay.cpp)
target_link_libraries(test_overlay PRIVATE posefree_engine GTest::gtest GTest::gtest_main)
target_include_directories(test_overlay PRIVATE ${CMAKE_SOURCE_DIR})
add_test(NAME test_overlay COMMAND test_overlay)
posefree_torch_free_test(test_overlay test_overlay posefree_engine)

# The charts (tools/plot.cpp, on PLplot).
add_executable(test_plot test_plot.cpp ${CMAKE_SOURCE_DIR}/tools/plot.cpp)
target_link_libraries(test_plot PRIVATE posefree_engine PkgConfig::PLPLOT GTest::gtest GTest::gtest_main)
target_include_directories(test_plot PRIVATE ${CMAKE_SOURCE_DIR})
add_test(NAME test_plot COMMAND test_plot)
posefree_torch_free_test(test_plot test_plot posefree_engine)

posefree_scale_test_timeouts()
