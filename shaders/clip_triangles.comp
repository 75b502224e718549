#version 460
// Third pass of the compute rasteriser, dispatched indirectly over the triangles that
// raster_triangles.comp found crossing the near plane or the guard band: clipped as the CPU
// reference does (clip_polygon.glsl), then the fan of the convex result filled, unless the fan
// would take more than this invocation's share of the loop budget (raster_fill.glsl): then the
// triangle goes to raster_large.comp, which clips it again and fills it in bounded units.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#extension GL_KHR_shader_subgroup_basic : require
#include "gpu_layouts.h"
#include "raster_common.glsl"
#include "clip_space.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 1) readonly buffer Positions { float positions[]; };
layout(std430, set = 0, binding = 2) readonly buffer Indices { uint indices[]; };
layout(std430, set = 0, binding = 3) buffer Visibility { uint64_t visibility[]; };
layout(std430, set = 0, binding = 4) readonly buffer ClipList {
  uint dispatch_x, dispatch_y, dispatch_z;
  uint count;
  uvec2 entries[];  // (hypothesis, triangle within its mesh)
} clip_list;
layout(std430, set = 0, binding = 5) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(std430, set = 0, binding = 6) buffer LargeList {
  uint dispatch_x, dispatch_y, dispatch_z;
  uint count;
  uvec2 entries[];
} large_list;
layout(push_constant) uniform Push { RasterPush pc; };

#include "raster_fill.glsl"
#include "clip_polygon.glsl"
#include "large_list.glsl"


void main() {
  const uint entry = gl_GlobalInvocationID.x;
  if (entry >= clip_list.count) return;
  const uint hyp = clip_list.entries[entry].x;
  const uint tri = clip_list.entries[entry].y;
  const HypothesisGpu h = hyps[hyp];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  W = pc.sizes.x;
  H = pc.sizes.y;
  raster_base = hyp * uint(W) * uint(H);

  ScreenVertex polygon[kMaxPolygon];
  const int n = clip_and_project(h, mesh, tri, pc.params.x, polygon);
  EdgeSetup fan[kMaxPolygon - 2];  // fan[v - 2]: triangle (0, v - 1, v)
  bool covers[kMaxPolygon - 2];
  int cost = 0, units = 0;
  for (int v = 2; v < n; ++v) {
    covers[v - 2] = setup_edges(xy(polygon[0]), xy(polygon[v - 1]), xy(polygon[v]), W, H, fan[v - 2]);
    if (!covers[v - 2]) continue;
    cost += fill_cost(fan[v - 2]);
    units += unit_count(fan[v - 2], kClippedUnitSamples);
  }
  // This invocation's share of the loop budget (triangle_setup.glsl), less the clipping loops,
  // which all lanes run together (under 200 iterations).
  if (cost > loop_share(200, gl_SubgroupSize)) {
    append_large(hyp | kClippedEntry, tri, units);
    return;
  }
  for (int v = 2; v < n; ++v)
    if (covers[v - 2]) fill_box(polygon[0], polygon[v - 1], polygon[v], fan[v - 2], tri);
}
