#version 460
// Second pass of the compute rasteriser: one workgroup per hypothesis, its invocations looping
// over the triangles of the hypothesis' own mesh. Triangles wholly inside the near plane and the
// guard band are filled here (raster_fill.glsl); the few that cross a plane are appended to a
// list that clip_triangles.comp handles, and large ones (128 px or more across, or of many
// samples), or any beyond this invocation's loop budget, to the list that raster_large.comp fills
// in bounded units. The set-up and fill here are 32-bit (triangle_setup.glsl, setup_edges32;
// raster_fill.glsl, fill_box32), which is exact for every triangle under 128 px across; the
// other passes keep the 64-bit set-up that takes any triangle. Keeping the clipping code
// out of this shader matters: on llvmpipe the SIMD lanes pay for every path any lane might take,
// and inlining the clipper here made every triangle 3x slower. A triangle's corners are one
// fetch from the mesh table's triangle texels (GpuMeshTable::triangle_texels) instead of three
// storage-buffer loads: llvmpipe runs a storage-buffer load as a loop over the SIMD lanes. The
// projected vertices stay a storage buffer, which measured faster here than a texel view
// (docs/engine.md, "Scoring without a visibility buffer").
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#extension GL_KHR_shader_subgroup_basic : require
#include "gpu_layouts.h"
#include "raster_common.glsl"

layout(local_size_x = 64) in;
layout(set = 0, binding = 0) uniform utextureBuffer triangles;  // the mesh table's (i0, i1, i2, 0)
layout(std430, set = 0, binding = 1) buffer Visibility { uint64_t visibility[]; };
layout(std430, set = 0, binding = 2) readonly buffer Screen { ScreenVertexGpu screen[]; };
layout(std430, set = 0, binding = 3) buffer ClipList {
  uint dispatch_x, dispatch_y, dispatch_z;  // indirect dispatch of clip_triangles.comp
  uint count;
  uvec2 entries[];                          // (hypothesis, triangle within its mesh)
} clip_list;
layout(std430, set = 0, binding = 4) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 5) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(std430, set = 0, binding = 6) buffer LargeList {
  uint dispatch_x, dispatch_y, dispatch_z;  // indirect dispatch of raster_large.comp
  uint count;
  uvec2 entries[];
} large_list;
layout(push_constant) uniform Push { RasterPush pc; };

#include "raster_fill.glsl"
#include "large_list.glsl"

// What the triangle loops do with a triangle: nothing (culled, or no sample), clip it, fill it
// in units (too large, 128 px or more across, or over this invocation's budget), or fill it here.
const int kSkip = 0, kClip = 1, kLarge = 2, kFill = 3;

// Triangle `tri` of the hypothesis whose projected vertices start at `base`, given what is left
// of the budget; v and e are set for kFill, e's box for kLarge. The set-up is 32-bit
// (setup_edges32): a triangle 128 px or more across goes to raster_large.comp, whose 64-bit set-up
// takes any, so that no 64-bit arithmetic is left in this loop (llvmpipe emulates it, and runs
// every branch whichever lanes take it: docs/engine.md, "32-bit only, and what llvmpipe runs").
int classify(int base, int first_triangle, uint tri, int budget, out ScreenVertexGpu v[3], out EdgeSetup32 e) {
  // Indices are local to the mesh, as are the slots of its projected vertices.
  const ivec3 corner = base + ivec3(texelFetch(triangles, first_triangle + int(tri)).xyz);
  v[0] = screen[corner.x];
  v[1] = screen[corner.y];
  v[2] = screen[corner.z];
  if ((v[0].outcode & v[1].outcode & v[2].outcode) != 0u) return kSkip;  // wholly beyond one plane
  if ((v[0].outcode | v[1].outcode | v[2].outcode) != 0u) return kClip;
  const int setup = setup_edges32(xy32(v[0]), xy32(v[1]), xy32(v[2]), W, H, e);
  if (setup == kNoSamples) return kSkip;
  if (setup == kTooLarge) return kLarge;
  return e.rows * e.columns > kLargeSamples || fill_cost(e.columns, e.rows) > budget ? kLarge : kFill;
}

void main() {
  // One workgroup per hypothesis, looping over the triangles (as transform_vertices.comp).
  const uint local = gl_WorkGroupID.y;       // hypothesis within this pass
  const uint hyp = uint(pc.counts.z) + local;
  const MeshEntryGpu mesh = meshes[hyps[hyp].tile.z];
  const int base = int(local) * pc.counts.w;
  const int first_triangle = int(mesh.first_index / 3u);
  W = pc.sizes.x;
  H = pc.sizes.y;
  raster_base = hyp * uint(W) * uint(H);
  // What this invocation may spend on fills (triangle_setup.glsl, loop_share): the steps of the
  // two triangle loops below, four iterations each, are reserved, since every step costs them
  // whatever it does.
  const int steps = int((mesh.triangle_count + gl_WorkGroupSize.x - 1u) / gl_WorkGroupSize.x);
  const int share = loop_share(8 * steps, gl_SubgroupSize);
  ScreenVertexGpu v[3];
  EdgeSetup32 e;
  // First walk: fill the triangles that need neither clipping nor units, and count the others.
  // Appending them here would cost every triangle the appends' atomics, since llvmpipe runs both
  // sides of every branch (docs/engine.md, "32-bit only, and what llvmpipe runs").
  int budget = share;
  uint deferred = 0u;
  for (uint tri = gl_LocalInvocationIndex; tri < mesh.triangle_count; tri += gl_WorkGroupSize.x) {
    const int what = classify(base, first_triangle, tri, budget, v, e);
    if (what == kFill) {
      budget -= fill_cost(e.columns, e.rows);
      fill_box32(v[0], v[1], v[2], e, tri);
    } else if (what != kSkip) {
      ++deferred;
    }
  }
  if (deferred == 0u) return;
  // Second walk, only where the first counted any: the same decisions in the same order (the
  // budget replayed), appending what the first walk left to the clip and large lists.
  budget = share;
  for (uint tri = gl_LocalInvocationIndex; tri < mesh.triangle_count; tri += gl_WorkGroupSize.x) {
    const int what = classify(base, first_triangle, tri, budget, v, e);
    if (what == kFill) {
      budget -= fill_cost(e.columns, e.rows);
    } else if (what == kClip) {
      const uint slot = atomicAdd(clip_list.count, 1u);
      if (slot % 64u == 0u) atomicAdd(clip_list.dispatch_x, 1u);  // one workgroup per 64 entries
      clip_list.entries[slot] = uvec2(hyp, tri);
    } else if (what == kLarge) {
      append_large(hyp, tri, unit_count(e.columns, e.rows, kUnitSamples));
    }
  }
}
