#version 460
// Fourth pass of the compute rasteriser, dispatched indirectly over the large list: triangles
// whose box is larger than kLargeSamples, or that did not fit their invocation's share of the
// loop budget in raster_triangles.comp or clip_triangles.comp (raster_fill.glsl). Workgroup
// (x, y, z) takes entry x + kEntriesPerRow z, and its invocation i unit 64 y + i of the triangle
// (of its clipped fan, in fan order): no subgroup loops over more than kUnitSamples samples,
// however large the triangle or the raster. Without this pass llvmpipe silently stopped filling
// such triangles part-way (a 286 x 286 px square at 640 x 480 came out 65,079 of 82,082 pixels).
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"
#include "clip_space.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 1) readonly buffer Positions { float positions[]; };
layout(std430, set = 0, binding = 2) readonly buffer Indices { uint indices[]; };
layout(std430, set = 0, binding = 3) buffer Visibility { uint64_t visibility[]; };
layout(std430, set = 0, binding = 4) readonly buffer Screen { ScreenVertexGpu screen[]; };
layout(std430, set = 0, binding = 5) readonly buffer LargeList {
  uint dispatch_x, dispatch_y, dispatch_z;
  uint count;
  uvec2 entries[];  // (hypothesis | kClippedEntry, triangle within its mesh)
} large_list;
layout(std430, set = 0, binding = 6) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(push_constant) uniform Push { RasterPush pc; };

#include "raster_fill.glsl"
#include "clip_polygon.glsl"

void main() {
  const uint entry = gl_WorkGroupID.x + kEntriesPerRow * gl_WorkGroupID.z;
  if (entry >= large_list.count) return;
  const uint hyp = large_list.entries[entry].x & ~kClippedEntry;
  const bool clipped = (large_list.entries[entry].x & kClippedEntry) != 0u;
  const uint tri = large_list.entries[entry].y;
  int unit = int(gl_WorkGroupID.y * gl_WorkGroupSize.x + gl_LocalInvocationIndex);
  const HypothesisGpu h = hyps[hyp];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  W = pc.sizes.x;
  H = pc.sizes.y;
  raster_base = hyp * uint(W) * uint(H);
  EdgeSetup e;
  if (!clipped) {
    // The projected vertices of this pass (hypothesis within the pass x the per-hypothesis stride).
    const uint base = (hyp - uint(pc.counts.z)) * uint(pc.counts.w);
    const uint first = mesh.first_index + 3u * tri;
    const ScreenVertex a = unpack(screen[base + indices[first]]);
    const ScreenVertex b = unpack(screen[base + indices[first + 1u]]);
    const ScreenVertex c = unpack(screen[base + indices[first + 2u]]);
    if (setup_edges(xy(a), xy(b), xy(c), W, H, e)) fill_unit(a, b, c, e, tri, unit, kUnitSamples);
    return;
  }
  ScreenVertex polygon[kMaxPolygon];
  const int n = clip_and_project(h, mesh, tri, pc.params.x, polygon);
  for (int v = 2; v < n; ++v) {
    if (!setup_edges(xy(polygon[0]), xy(polygon[v - 1]), xy(polygon[v]), W, H, e)) continue;
    const int units = unit_count(e, kClippedUnitSamples);
    if (unit < units) {
      fill_unit(polygon[0], polygon[v - 1], polygon[v], e, tri, unit, kClippedUnitSamples);
      return;
    }
    unit -= units;
  }
}
