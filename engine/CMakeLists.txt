add_library(posefree_engine
  atomic_file.cpp
  geometry.cpp
  mask_stats.cpp
  mesh.cpp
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
  silhouette_stats.cpp
  image_export.cpp
  mask_readback.cpp
  lod_fidelity.cpp
  views.cpp
)
target_include_directories(posefree_engine PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_definitions(posefree_engine PUBLIC VULKAN_HPP_NO_CONSTRUCTORS GLM_FORCE_DEPTH_ZERO_TO_ONE)
target_link_libraries(posefree_engine
  PUBLIC Vulkan::Vulkan glm::glm spdlog::spdlog fmt::fmt
  PRIVATE posefree_shaders assimp::assimp TinyGLTF::TinyGLTF meshoptimizer::meshoptimizer
          PNG::PNG OpenMP::OpenMP_CXX Threads::Threads)
