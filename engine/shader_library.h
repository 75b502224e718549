// SPIR-V of every shader, compiled from shaders/ at build time and embedded in the binary.
#pragma once

#include <cstdint>
#include <span>

namespace posefree::shaders {

std::span<const uint32_t> transform_vertices_comp();
std::span<const uint32_t> raster_triangles_comp();
std::span<const uint32_t> clip_triangles_comp();
std::span<const uint32_t> raster_large_comp();
std::span<const uint32_t> raster_pipeline_vert();
std::span<const uint32_t> raster_pipeline_layers_vert();
std::span<const uint32_t> raster_pipeline_frag();
std::span<const uint32_t> reduce_masks_comp();
std::span<const uint32_t> export_images_comp();
std::span<const uint32_t> compose_state_comp();
std::span<const uint32_t> pack_masks_comp();
std::span<const uint32_t> silhouette_stats_comp();

}  // namespace posefree::shaders
