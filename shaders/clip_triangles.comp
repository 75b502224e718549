#version 460
// Third pass of the compute rasteriser, dispatched indirectly over the triangles that
// raster_triangles.comp found crossing the near plane or the guard band: Sutherland-Hodgman in
// camera space, as the CPU reference does, then a fan of the convex result. The crossing point
// is always interpolated from the kept vertex, so an edge shared by two triangles clips alike.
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
layout(std430, set = 0, binding = 4) readonly buffer ClipList {
  uint dispatch_x, dispatch_y, dispatch_z;
  uint count;
  uvec2 entries[];  // (hypothesis, triangle within its mesh)
} clip_list;
layout(std430, set = 0, binding = 5) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(push_constant) uniform Push { RasterPush pc; };

#include "raster_fill.glsl"

const int kMaxPolygon = 8;  // a triangle clipped by 5 planes

ScreenVertex project(vec4 K, float near_z, vec3 p) {
  const ivec2 xy = snapped_edge_coordinates(K, p);
  return ScreenVertex(int64_t(xy.x), int64_t(xy.y), near_z / p.z);
}

void main() {
  const uint entry = gl_GlobalInvocationID.x;
  if (entry >= clip_list.count) return;
  const uint hyp = clip_list.entries[entry].x;
  const uint tri = clip_list.entries[entry].y;
  const HypothesisGpu h = hyps[hyp];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  const float near_z = pc.params.x;
  W = pc.sizes.x;
  H = pc.sizes.y;
  raster_base = hyp * uint(W) * uint(H);

  vec3 poly[kMaxPolygon];
  vec3 next[kMaxPolygon];
  uint planes = 0u;
  for (int k = 0; k < 3; ++k) {
    const uint v = mesh.first_vertex + indices[mesh.first_index + 3u * tri + uint(k)];
    poly[k] = to_camera(h, vec3(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]));
    planes |= outcode(h.intrinsics, near_z, poly[k]);
  }
  if ((planes & kInvalid) != 0u) return;
  int n = 3;
  for (int k = 0; k < kPlaneCount && n >= 3; ++k) {
    if ((planes & (1u << k)) == 0u) continue;
    int m = 0;
    for (int v = 0; v < n; ++v) {
      const vec3 p = poly[v];
      const vec3 q = poly[(v + 1) % n];
      const float fp = plane_value(k, h.intrinsics, near_z, p);
      const float fq = plane_value(k, h.intrinsics, near_z, q);
      if (fp >= 0.0) next[m++] = p;
      if ((fp >= 0.0) != (fq >= 0.0))
        next[m++] = fp >= 0.0 ? p + (q - p) * (fp / (fp - fq)) : q + (p - q) * (fq / (fq - fp));
    }
    n = m;
    for (int v = 0; v < n; ++v) poly[v] = next[v];
  }
  if (n < 3) return;
  const ScreenVertex s0 = project(h.intrinsics, near_z, poly[0]);
  ScreenVertex prev = project(h.intrinsics, near_z, poly[1]);
  for (int v = 2; v < n; ++v) {
    const ScreenVertex cur = project(h.intrinsics, near_z, poly[v]);
    fill_triangle(s0, prev, cur, tri);
    prev = cur;
  }
}
