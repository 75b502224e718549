#version 460
// The reward's statistics without a visibility buffer (engine/silhouette_stats.h): one workgroup
// per hypothesis rasterises its mesh's silhouette into a bit mask in shared memory and reduces it
// against the hypothesis' packed target: area, intersection, union, centroid sums, box. A
// silhouette needs no depth and no triangle id, so nothing is cleared in device memory and
// nothing leaves the pass but 48 bytes of statistics; the invocations loop over triangles and
// words instead of being one each (on llvmpipe an invocation costs far more than a loop
// iteration). The vertices were projected once per hypothesis by transform_vertices.comp, the
// compute rasteriser's own first pass, in the same submission.
//
// A triangle's record (its three indices) and its projected corners are read through uniform
// texel buffers: llvmpipe turns a texel fetch into one vector gather, where a storage-buffer or
// shared-memory load whose address differs between lanes is a loop over the SIMD lanes. Measured,
// that was no slower, and with full meshes a little faster (docs/engine.md, "Scoring without a
// visibility buffer"); most of this pass's time is now the row spans' ORs into the shared mask
// (same section, "32-bit only").
//
// Coverage is exactly raster_fill.glsl's (triangle_setup.glsl, the CPU reference's rule: snapped
// vertices, exact integer edge functions, top-left fill rule), in 32-bit integers only
// (setup_edges32): llvmpipe 22 runs every branch of a shader whichever lanes take it, so the
// 64-bit set-up and spans that huge triangles need cost every triangle as long as they are in
// the shader (docs/engine.md, "32-bit only"). Three kinds of hypothesis are flagged
// (needs_general_path) and scored by the caller with the general rasteriser, which fills any
// triangle: one with a triangle 128 px or more across (its edge functions may not fit 32 bits),
// one with a triangle that crosses the near plane or the guard band (not clipped here: keeping
// the clipper out keeps the SIMD lanes on one code path), and one whose triangles would make a
// subgroup loop beyond llvmpipe's limit (raster_fill.glsl, "Loop budget"; many triangles
// spanning many rows).
//
// A mesh that is a closed surface (MeshEntryGpu.closed_surface) has each sample covered by as many
// triangles of one screen winding as of the other (engine/silhouette_order.h), so only the
// positive-winding ones are drawn: the same mask from about half the set-ups and ORs. Its
// triangles come grouped by the direction of their normals, so that the lanes of a SIMD vector
// mostly skip together (docs/engine.md, "One winding of a closed surface").
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_KHR_shader_subgroup_basic : require
#include "gpu_layouts.h"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
// [hypotheses of this dispatch][counts.y] ScreenVertexGpu (x, y, d_bits, outcode) as RGBA32I.
layout(set = 0, binding = 1) uniform itextureBuffer screen_vertices;
// The mesh table's (i0, i1, i2, 0) in its silhouette order (GpuMeshTable::silhouette_triangle_texels).
layout(set = 0, binding = 2) uniform utextureBuffer triangles;
layout(std430, set = 0, binding = 3) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(std430, set = 0, binding = 4) readonly buffer Targets { uint target_bits[]; };
layout(std430, set = 0, binding = 5) writeonly buffer Stats { MaskStatsGpu stats[]; };
// The targets' ignore regions (engine/target_masks.h), in the layout of target_bits.
layout(std430, set = 0, binding = 6) readonly buffer Ignore { uint ignore_bits[]; };
layout(push_constant) uniform Push { SilhouettePush pc; };

// Shared memory: 12 KiB in all, within every device's (the Vulkan minimum is 16 KiB).
// Largest raster: kMaxMaskWords words of 32 pixels.
const uint kMaxMaskWords = 3072u;
shared uint s_mask[kMaxMaskWords];
shared uint s_needs_general_path;
shared uint s_area, s_target, s_inter, s_union, s_sum_x, s_sum_y, s_min_x, s_min_y, s_max_x, s_max_y;

#include "triangle_setup.glsl"
#include "silhouette_span.glsl"

void main() {
  const uint local = gl_WorkGroupID.x;  // hypothesis within this dispatch
  const uint hyp = uint(pc.counts.x) + local;
  const uint lid = gl_LocalInvocationIndex;
  const uint words_per_row = uint(pc.sizes.z);
  const uint words = uint(pc.sizes.y) * words_per_row;
  if (lid == 0u) {
    s_needs_general_path = 0u;
    s_area = 0u; s_target = 0u; s_inter = 0u; s_union = 0u; s_sum_x = 0u; s_sum_y = 0u;
    s_min_x = 0xFFFFFFFFu; s_min_y = 0xFFFFFFFFu; s_max_x = 0u; s_max_y = 0u;
  }
  for (uint k = lid; k < words; k += gl_WorkGroupSize.x) s_mask[k] = 0u;

  const HypothesisGpu h = hyps[hyp];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  const int base = int(local) * pc.counts.y;
  const int first_triangle = int(mesh.first_index / 3u);
  const bool closed_surface = mesh.closed_surface != 0u;
  barrier();

  // What this invocation may spend on row spans (triangle_setup.glsl, loop_share): four
  // iterations per step of every loop over triangles and words are reserved.
  const uint group = gl_WorkGroupSize.x;
  const uint steps = (mesh.triangle_count + group - 1u) / group + 2u * ((words + group - 1u) / group);
  int budget = loop_share(4 * int(steps), gl_SubgroupSize);
  for (uint tri = lid; tri < mesh.triangle_count; tri += gl_WorkGroupSize.x) {
    const ivec3 corner = base + ivec3(texelFetch(triangles, first_triangle + int(tri)).xyz);
    const ivec4 a = texelFetch(screen_vertices, corner.x), b = texelFetch(screen_vertices, corner.y),
                c = texelFetch(screen_vertices, corner.z);
    const uint o0 = uint(a.w), o1 = uint(b.w), o2 = uint(c.w);  // outcodes
    if ((o0 & o1 & o2) != 0u) continue;  // wholly beyond one plane
    if ((o0 | o1 | o2) != 0u) {
      s_needs_general_path = 1u;
      continue;
    }
    EdgeSetup32 e;
    const int setup = setup_edges32(a.xy, b.xy, c.xy, pc.sizes.x, pc.sizes.y, e);
    if (setup == kNoSamples) continue;
    if (setup == kSetUp && e.swapped && closed_surface) continue;  // drawn by the other winding
    if (setup == kTooLarge) {  // 64-bit edge functions: the general rasteriser has them
      s_needs_general_path = 1u;
      continue;
    }
    // A triangle costs its rows, each at most the words its box spans and four more.
    const int cost = e.rows * (4 + ((e.first.x + e.columns - 1) >> 5) - (e.first.x >> 5) + 1);
    if (cost > budget) {
      s_needs_general_path = 1u;
      continue;
    }
    budget -= cost;
    fill_spans(e);
  }
  barrier();

  // Reduction, a word (32 pixels) per step. sum_x adds each set bit's column: 32 w per bit plus
  // the bit's index, whose binary digits are counted by the masks of the bits with that digit.
  const int target_index = h.tile.w;
  const uint target_base = target_index >= 0 ? uint(target_index) * words : 0u;
  uint area = 0u, target = 0u, inter = 0u, uni = 0u, sum_x = 0u, sum_y = 0u;
  uint min_x = 0xFFFFFFFFu, min_y = 0xFFFFFFFFu, max_x = 0u, max_y = 0u;
  for (uint k = lid; k < words; k += gl_WorkGroupSize.x) {
    const uint m = s_mask[k];
    const uint t = target_index >= 0 ? target_bits[target_base + k] : 0u;
    const uint ig = target_index >= 0 ? ignore_bits[target_base + k] : 0u;
    const uint y = k / words_per_row, x0 = 32u * (k - y * words_per_row);
    const uint n = uint(bitCount(m));
    area += n;
    target += uint(bitCount(t));
    inter += uint(bitCount(m & t));
    uni += uint(bitCount((m & ~ig) | t));
    sum_x += x0 * n + uint(bitCount(m & 0xAAAAAAAAu)) + 2u * uint(bitCount(m & 0xCCCCCCCCu)) +
             4u * uint(bitCount(m & 0xF0F0F0F0u)) + 8u * uint(bitCount(m & 0xFF00FF00u)) +
             16u * uint(bitCount(m & 0xFFFF0000u));
    sum_y += y * n;
    if (m != 0u) {
      min_x = min(min_x, x0 + uint(findLSB(m)));
      max_x = max(max_x, x0 + uint(findMSB(m)));
      min_y = min(min_y, y);
      max_y = max(max_y, y);
    }
  }
  atomicAdd(s_area, area); atomicAdd(s_target, target);
  atomicAdd(s_inter, inter); atomicAdd(s_union, uni);
  atomicAdd(s_sum_x, sum_x); atomicAdd(s_sum_y, sum_y);
  atomicMin(s_min_x, min_x); atomicMin(s_min_y, min_y);
  atomicMax(s_max_x, max_x); atomicMax(s_max_y, max_y);
  barrier();

  if (lid == 0u) {
    MaskStatsGpu s;
    s.area = s_area; s.target_area = s_target; s.intersection = s_inter; s.union_area = s_union;
    s.sum_x = s_sum_x; s.sum_y = s_sum_y;
    s.min_x = s_min_x; s.min_y = s_min_y; s.max_x = s_max_x; s.max_y = s_max_y;
    s.needs_general_path = s_needs_general_path; s.pad1 = 0u;
    stats[hyp] = s;
  }
}
