#version 460
// First pass of the compute rasteriser: every vertex of every hypothesis transformed, classified
// against the clip planes and projected once (a mesh has about half as many vertices as
// triangles, so this is 6x fewer transforms than doing it per triangle corner). One workgroup
// per hypothesis loops over its own mesh's vertices.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"
#include "clip_space.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 1) readonly buffer Positions { float positions[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Screen { ScreenVertexGpu screen[]; };
layout(std430, set = 0, binding = 3) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(push_constant) uniform Push { RasterPush pc; };

void main() {
  // Looping within a workgroup instead of one invocation per vertex: on llvmpipe an invocation
  // costs more than a loop iteration (docs/engine.md).
  const uint local = gl_WorkGroupID.y;     // hypothesis within this pass
  const HypothesisGpu h = hyps[uint(pc.counts.z) + local];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  for (uint v = gl_LocalInvocationIndex; v < mesh.vertex_count; v += gl_WorkGroupSize.x) {
    const uint k = mesh.first_vertex + v;
    const vec3 p = to_camera(h, vec3(positions[3u * k], positions[3u * k + 1u], positions[3u * k + 2u]));
    ScreenVertexGpu s;
    s.outcode = outcode(h.intrinsics, pc.params.x, p);
    s.x = 0;
    s.y = 0;
    s.d_bits = 0u;
    if (s.outcode == 0u) {
      const ivec2 xy = snapped_edge_coordinates(h.intrinsics, p);
      s.x = xy.x;
      s.y = xy.y;
      s.d_bits = floatBitsToUint(pc.params.x / p.z);
    }
    screen[local * uint(pc.counts.w) + v] = s;
  }
}
