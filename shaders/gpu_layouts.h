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
// atomic max keeps the nearest surface), low word = triangle index + 1, the index counted within
// the hypothesis' own mesh (the export pass finds the mesh through HypothesisGpu::tile.z). 0 means
// empty.

// One pose hypothesis: where and how it is drawn, and what it is compared against.
POSEFREE_STRUCT HypothesisGpu {
  vec4 pose_row0;   // [R | t] row 0 (object-to-camera, t in mm)
  vec4 pose_row1;   // row 1
  vec4 pose_row2;   // row 2
  vec4 intrinsics;  // fx, fy, cx, cy of the hypothesis' raster (OpenCV convention)
  ivec4 tile;       // x, y: tile origin in the pipeline rasteriser's atlas; z: mesh (index into
                    // the mesh table's MeshEntryGpu); w: target or -1
};

// One mesh of a mesh table (engine/gpu_mesh_table.h): where its vertices and triangles sit in the
// table's concatenated buffers. Indices are local to the mesh, so corner k of its triangle t is
// vertex first_vertex + indices[first_index + 3 t + k] of the table.
POSEFREE_STRUCT MeshEntryGpu {
  uint first_vertex;
  uint vertex_count;
  uint first_index;     // in indices (3 per triangle)
  uint triangle_count;
  uint textured;        // 1: colour is vertex colour x layer texture_layer of the table's texture
  uint texture_layer;
  uint closed_surface;  // 1: a closed surface (engine/silhouette_order.h): the silhouette pass
                        // draws its positive-winding triangles only
  uint pad1;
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
  uint needs_general_path;  // silhouette_stats.comp: 1 when a triangle crosses the near plane or
                            // the guard band, or the triangles exceed the pass's loop budget, so
                            // that the hypothesis must be scored by the general path
  uint pad1;
};

// Push constants of the rasterisers (transform_vertices.comp, raster_triangles.comp,
// raster_pipeline.vert/.frag).
POSEFREE_STRUCT RasterPush {
  ivec4 sizes;   // raster width, raster height, atlas width, atlas height (pipeline only)
  ivec4 counts;  // triangles, hypotheses in this pass, first hypothesis of the pass, vertices:
                 // the largest among the meshes the batch draws (each workgroup loops over its
                 // own mesh's); the vertex count is the per-hypothesis stride of the projected
                 // vertices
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

// Push constants of silhouette_stats.comp.
POSEFREE_STRUCT SilhouettePush {
  ivec4 sizes;   // raster width, raster height, 32-bit words per mask row, target count
  ivec4 counts;  // first hypothesis of this dispatch, projected vertices per hypothesis (the
                 // stride of transform_vertices.comp's output), unused x2
  vec4 params;   // near plane (mm), unused x3
};

// Bit masks (TargetMasks' packed copy, silhouette_stats.comp's shared mask): per mask, rows of
// words_per_row = ceil(width / 32) words; bit b of word k of a row is pixel 32 k + b, and the
// bits past the width are 0.
// Push constants of pack_masks.comp: target masks (bytes) into bit masks.
POSEFREE_STRUCT PackPush {
  ivec4 sizes;   // mask width, mask height, 32-bit words per mask row, first slot
  ivec4 counts;  // slots to pack, unused x3
};

// Push constants of export_images.comp.
POSEFREE_STRUCT ExportPush {
  ivec4 sizes;  // tile width, tile height, hypotheses in this dispatch, first destination slot
  ivec4 first;  // x: first hypothesis of the dispatch; y, z, w unused (what is written is a
                // specialisation constant of the pass)
  vec4 params;  // near plane (mm), ambient term, diffuse intensity, unused
  vec4 light;   // xyz: unit direction towards a directional light (camera frame), or zero for
                // the headlight (engine/image_export.h's ExportLighting); w unused
};

// One state request of compose_state.comp (envs/observation.cpp): where the zoom window and the
// reward frame sit in the full image, and which output row, observed image and target it uses.
POSEFREE_STRUCT ComposeRequestGpu {
  vec4 window;  // x, y, width, height in full-image edge coordinates
  ivec4 box;    // x, y, width, height in full-image pixels: [x, x + width) x [y, y + height)
  vec4 frame;   // the reward frame holding the slot's target mask (full-image edge coordinates)
  ivec4 slot;   // x: output row, layer of the observed image and target mask slot; y, z, w unused
};

// Push constants of compose_state.comp.
POSEFREE_STRUCT ComposePush {
  ivec4 sizes;  // state width, state height, requests in this batch, unused (the target channel
                // and the crops are specialisation constants of the pass)
  vec4 image;   // observed image width, height; target mask (reward frame) width, height (pixels)
  vec4 shading; // the rendered colour's ambient term and diffuse intensity (engine/image_export.h's
                // ExportLighting); z, w unused
  vec4 light;   // xyz: ExportLighting::to_light (zero: the headlight); w unused
};

// Pixels per side of the block of one hypothesis that a workgroup of a shading pass covers, in
// 8 x 8 tiles (export_images.comp, compose_state.comp): the hypothesis, its request and its mesh
// entry are then loaded once per block rather than once per pixel (on llvmpipe every storage
// buffer load is a loop over the SIMD lanes), and a block is 64 tiles, far inside llvmpipe's loop
// budget (triangle_setup.glsl) at any resolution.
const uint kShadeBlock = 64u;

#ifdef __cplusplus
static_assert(sizeof(ComposeRequestGpu) == 64);
static_assert(sizeof(ComposePush) == 64);
static_assert(sizeof(HypothesisGpu) == 80);
static_assert(sizeof(MeshEntryGpu) == 32);
static_assert(sizeof(ExportPush) == 64);
static_assert(sizeof(MaskStatsGpu) == 48);
static_assert(sizeof(ScreenVertexGpu) == 16);
static_assert(sizeof(SilhouettePush) == 48);
static_assert(sizeof(PackPush) == 32);
}  // namespace posefree::gpu
#undef POSEFREE_STRUCT
#endif

#endif  // POSEFREE_GPU_LAYOUTS_H
