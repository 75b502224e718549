add_library(posefree_engine
  atomic_file.cpp
  geometry.cpp
  mask_stats.cpp
  mesh.cpp
  mesh_assimp.cpp
  mesh_gltf.cpp
  ply_file.cpp
  mesh_lod.cpp
  cpu_raster.cpp
  image_io.cpp
  vk/context.cpp
  vk/resources.cpp
  vk/pipelines.cpp
  vk/gpu_timer.cpp
  shader_library.cpp
  atlas.cpp
  gpu_mesh_table.cpp
  batch_renderer.cpp
  target_masks.cpp
  mask_reducer.cpp
  gpu_records.cpp
  silhouette_order.cpp
  silhouette_stats.cpp
  image_export.cpp
  mesh_shading.cpp
  mask_readback.cpp
  lod_fidelity.cpp
  pose_renderer.cpp
  views.cpp
)
target_include_directories(posefree_engine PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
                                                  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/posefree>)
target_compile_definitions(posefree_engine PUBLIC VULKAN_HPP_NO_CONSTRUCTORS GLM_FORCE_DEPTH_ZERO_TO_ONE)
# TinyGLTF before assimp, and the order matters: Debian's libdraco (an assimp dependency) exports
# its own, older build of tinygltf under the same symbol names, and the dynamic linker binds each
# symbol to the first library that defines it, in the order the executable lists them. With draco
# first, load_mesh called draco's copy: every glTF failed to load ("FS callback not set") and a
# harness crashed (docs/reliability.md, "Fuzzing"). tests/test_cli_render.sh loads glTF and GLB
# through the posefree executable itself.
target_link_libraries(posefree_engine
  PUBLIC Vulkan::Vulkan glm::glm spdlog::spdlog fmt::fmt
  PRIVATE $<BUILD_INTERFACE:posefree_shaders> TinyGLTF::TinyGLTF assimp::assimp meshoptimizer::meshoptimizer
          PNG::PNG Threads::Threads)
# `omp simd` only (the diameter's inner loop); threads are engine/parallel_for.h's.
target_compile_options(posefree_engine PRIVATE -fopenmp-simd)
