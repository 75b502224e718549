# GLSL -> SPIR-V at build time, embedded as uint32_t arrays (generated headers), so no shader
# file is looked up at run time. One shader file per pass; the stage is the file extension.
set(POSEFREE_SHADERS
  transform_vertices.comp
  raster_triangles.comp
  clip_triangles.comp
  raster_large.comp
  raster_pipeline.vert
  raster_pipeline_layers.vert
  raster_pipeline.frag
  reduce_masks.comp
  export_images.comp
  compose_state.comp
  pack_masks.comp
  silhouette_stats.comp
)
set(generated_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
file(MAKE_DIRECTORY ${generated_dir}/shaders)
set(headers)
foreach(src ${POSEFREE_SHADERS})
  string(REPLACE "." "_" var ${src})
  set(out ${generated_dir}/shaders/${src}.spv.h)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${GLSLANG_VALIDATOR} --quiet -V --target-env vulkan1.2 -I${CMAKE_CURRENT_SOURCE_DIR}
            --vn spv_${var} -o ${out} ${CMAKE_CURRENT_SOURCE_DIR}/${src}
    DEPENDS ${src} gpu_layouts.h raster_common.glsl clip_space.glsl raster_fill.glsl raster_pipeline_body.glsl
            clip_polygon.glsl large_list.glsl
            silhouette_span.glsl triangle_setup.glsl shade.glsl
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    COMMENT "glslang: ${src}")
  list(APPEND headers ${out})
endforeach()
add_custom_target(posefree_shader_headers DEPENDS ${headers})
add_library(posefree_shaders INTERFACE)
add_dependencies(posefree_shaders posefree_shader_headers)
target_include_directories(posefree_shaders INTERFACE ${generated_dir} ${CMAKE_SOURCE_DIR})
