#include "engine/shader_library.h"

#include "shaders/clip_triangles.comp.spv.h"
#include "shaders/compose_state.comp.spv.h"
#include "shaders/export_images.comp.spv.h"
#include "shaders/pack_masks.comp.spv.h"
#include "shaders/raster_large.comp.spv.h"
#include "shaders/raster_pipeline.frag.spv.h"
#include "shaders/raster_pipeline.vert.spv.h"
#include "shaders/raster_pipeline_layers.vert.spv.h"
#include "shaders/raster_triangles.comp.spv.h"
#include "shaders/reduce_masks.comp.spv.h"
#include "shaders/silhouette_stats.comp.spv.h"
#include "shaders/transform_vertices.comp.spv.h"

namespace posefree::shaders {

std::span<const uint32_t> transform_vertices_comp() { return spv_transform_vertices_comp; }
std::span<const uint32_t> raster_pipeline_layers_vert() { return spv_raster_pipeline_layers_vert; }
std::span<const uint32_t> raster_triangles_comp() { return spv_raster_triangles_comp; }
std::span<const uint32_t> raster_pipeline_vert() { return spv_raster_pipeline_vert; }
std::span<const uint32_t> raster_pipeline_frag() { return spv_raster_pipeline_frag; }
std::span<const uint32_t> clip_triangles_comp() { return spv_clip_triangles_comp; }
std::span<const uint32_t> raster_large_comp() { return spv_raster_large_comp; }
std::span<const uint32_t> reduce_masks_comp() { return spv_reduce_masks_comp; }
std::span<const uint32_t> export_images_comp() { return spv_export_images_comp; }
std::span<const uint32_t> compose_state_comp() { return spv_compose_state_comp; }
std::span<const uint32_t> pack_masks_comp() { return spv_pack_masks_comp; }
std::span<const uint32_t> silhouette_stats_comp() { return spv_silhouette_stats_comp; }

}  // namespace posefree::shaders
