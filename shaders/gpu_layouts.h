// Buffer layouts and push constants shared by the C++ host code and the GLSL shaders (std430,
// every struct padded to 16 bytes by hand so both sides agree without surprises).
#ifndef POSEFREE_GPU_LAYOUTS_H
#define POSEFREE_GPU_LAYOUTS_H

#ifdef __cplusplus
#include <cstdint>
#include <glm/glm.hpp>
namespace posefree::gpu {
using vec4 = glm::vec4;
using ivec4 = glm::ivec4;
using uint = uint32_t;
#define POSEFREE_STRUCT struct alignas(16)
#else
#define POSEFREE_STRUCT struct
#endif

// The visibility buffer, [N][H][W] 64-bit words, is what both rasterisers write and every later
// pass reads: high word = float bits of the reversed depth d = near / Z (larger is nearer, so an
// atomic max keeps the nearest surface), low word = triangle index + 1. 0 means empty.

// One pose hypothesis: where and how it is drawn, and what it is compared against.
POSEFREE_STRUCT HypothesisGpu {
  vec4 pose_row0;   // [R | t] row 0 (object-to-camera, t in mm)
  vec4 pose_row1;   // row 1
  vec4 pose_row2;   // row 2
  vec4 intrinsics;  // fx, fy, cx, cy of the hypothesis' raster (OpenCV convention)
  ivec4 tile;       // x, y: tile origin in the pipeline rasteriser's atlas; z unused; w: target or -1
};

// Per-hypothesis result of the mask reduction. Boxes are inclusive pixel bounds; an empty mask
// leaves min > max.
POSEFREE_STRUCT MaskStatsGpu {
  uint area;
  uint target_area;
  uint intersection;
  uint union_area;
  uint sum_x;  // sum of pixel column indices over the mask
  uint sum_y;
  uint min_x;
  uint min_y;
  uint max_x;
  uint max_y;
  uint pad0;
  uint pad1;
};

// Push constants of the rasterisers (transform_vertices.comp, raster_triangles.comp,
// raster_pipeline.vert/.frag).
POSEFREE_STRUCT RasterPush {
  ivec4 sizes;   // raster width, raster height, atlas width, atlas height (pipeline only)
  ivec4 counts;  // triangles, hypotheses in this pass, first hypothesis of the pass, vertices
  vec4 params;   // near plane (mm), unused x3
};

// A vertex of one hypothesis after transform_vertices.comp: snapped fixed-point edge
// coordinates (8 sub-pixel bits), d = near / Z as float bits, and the clip outcode (0: inside
// the near plane and the guard band; only then are x, y, d valid).
POSEFREE_STRUCT ScreenVertexGpu {
  int x;
  int y;
  uint d_bits;
  uint outcode;
};

// Push constants of reduce_masks.comp.
POSEFREE_STRUCT ReducePush {
  ivec4 sizes;  // tile width, tile height, hypothesis count, target count
};

// Push constants of export_images.comp.
POSEFREE_STRUCT ExportPush {
  ivec4 sizes;  // tile width, tile height, hypothesis count, first destination slot
  ivec4 what;   // x: write mask, y: write depth, z: write colour; w: mesh has a texture
  vec4 params;  // near plane (mm), unused x3
};

#ifdef __cplusplus
static_assert(sizeof(HypothesisGpu) == 80);
static_assert(sizeof(MaskStatsGpu) == 48);
static_assert(sizeof(ScreenVertexGpu) == 16);
}  // namespace posefree::gpu
#undef POSEFREE_STRUCT
#endif

#endif  // POSEFREE_GPU_LAYOUTS_H
