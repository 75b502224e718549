# One test executable per unit, named after it. Vulkan tests run with validation layers on and
# fail on any validation message (tests/vk_test_env.h). The LINEMOD meshes come from
# ../shared/data/lmo (POSEFREE_LMO_DIR overrides).
set(POSEFREE_LMO_DIR "${CMAKE_SOURCE_DIR}/../shared/data/lmo" CACHE PATH "LM-O sample in BOP format")
set(POSEFREE_TESTS
  test_geometry
  test_mask_stats
  test_mesh
  test_mesh_lod
  test_cpu_raster
  test_image_io
  test_vk_context
  test_batch_renderer
  test_mask_reducer
  test_image_export
)
foreach(name ${POSEFREE_TESTS})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE posefree_engine nlohmann_json::nlohmann_json TinyGLTF::TinyGLTF
                                        GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    POSEFREE_LMO_DIR="${POSEFREE_LMO_DIR}" POSEFREE_ASSETS_DIR="${CMAKE_SOURCE_DIR}/assets")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 900)
endforeach()

# The environment side.
set(POSEFREE_ENV_TESTS
  test_bop_dataset
  test_bop_results
  test_pose_update
  test_reward
)
foreach(name ${POSEFREE_ENV_TESTS})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE posefree_envs nlohmann_json::nlohmann_json
                                        GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE POSEFREE_LMO_DIR="${POSEFREE_LMO_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 300)
endforeach()

# The command-line tools, end to end.
add_test(NAME test_cli_render
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_cli_render.sh $<TARGET_FILE:posefree>
                 ${CMAKE_SOURCE_DIR}/assets)
set_tests_properties(test_cli_render PROPERTIES ENVIRONMENT "POSEFREE_VALIDATION=1" TIMEOUT 300)
