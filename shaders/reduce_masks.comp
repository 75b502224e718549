#version 460
// One workgroup per hypothesis: area, intersection and union with its target mask, and the sums
// and bounds behind the centroid and box. Only these scalars leave the device.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_8bit_storage : require
#include "gpu_layouts.h"

layout(local_size_x = 64, local_size_y = 4) in;
layout(std430, set = 0, binding = 0) readonly buffer Visibility { uvec2 visibility[]; };  // .x: triangle + 1
layout(std430, set = 0, binding = 1) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 2) readonly buffer Targets { uint8_t target_pixels[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Stats { MaskStatsGpu stats[]; };
// The targets' ignore regions: bit masks, (W + 31) / 32 words a row (engine/target_masks.h).
layout(std430, set = 0, binding = 4) readonly buffer Ignore { uint ignore_bits[]; };
layout(push_constant) uniform Push { ReducePush pc; };

shared uint s_area, s_target, s_inter, s_union, s_sum_x, s_sum_y, s_min_x, s_min_y, s_max_x, s_max_y;

void main() {
  if (gl_LocalInvocationIndex == 0) {
    s_area = 0; s_target = 0; s_inter = 0; s_union = 0; s_sum_x = 0; s_sum_y = 0;
    s_min_x = 0xFFFFFFFFu; s_min_y = 0xFFFFFFFFu; s_max_x = 0; s_max_y = 0;
  }
  barrier();

  const uint hyp = gl_WorkGroupID.x;
  const int target_index = hyps[hyp].tile.w;
  const uint W = uint(pc.sizes.x), H = uint(pc.sizes.y);
  const bool has_target = target_index >= 0;
  const uint target_base = has_target ? uint(target_index) * W * H : 0u;
  const uint raster_base = hyp * W * H;
  const uint words_per_row = (W + 31u) / 32u;
  const uint ignore_base = has_target ? uint(target_index) * words_per_row * H : 0u;

  uint area = 0, target = 0, inter = 0, uni = 0, sum_x = 0, sum_y = 0;
  uint min_x = 0xFFFFFFFFu, min_y = 0xFFFFFFFFu, max_x = 0, max_y = 0;
  for (uint y = gl_LocalInvocationID.y; y < H; y += gl_WorkGroupSize.y) {
    for (uint x = gl_LocalInvocationID.x; x < W; x += gl_WorkGroupSize.x) {
      const uint p = y * W + x;
      const bool m = visibility[raster_base + p].x != 0u;
      const bool t = has_target && uint(target_pixels[target_base + p]) != 0u;
      const bool ig = has_target && ((ignore_bits[ignore_base + y * words_per_row + x / 32u] >> (x % 32u)) & 1u) != 0u;
      target += uint(t);
      inter += uint(m && t);
      uni += uint((m && !ig) || t);
      area += uint(m);
      sum_x += m ? x : 0u;
      sum_y += m ? y : 0u;
      min_x = m ? min(min_x, x) : min_x;
      max_x = m ? max(max_x, x) : max_x;
      min_y = m ? min(min_y, y) : min_y;
      max_y = m ? max(max_y, y) : max_y;
    }
  }
  atomicAdd(s_area, area); atomicAdd(s_target, target);
  atomicAdd(s_inter, inter); atomicAdd(s_union, uni);
  atomicAdd(s_sum_x, sum_x); atomicAdd(s_sum_y, sum_y);
  atomicMin(s_min_x, min_x); atomicMin(s_min_y, min_y);
  atomicMax(s_max_x, max_x); atomicMax(s_max_y, max_y);
  barrier();

  if (gl_LocalInvocationIndex == 0) {
    MaskStatsGpu s;
    s.area = s_area; s.target_area = s_target; s.intersection = s_inter; s.union_area = s_union;
    s.sum_x = s_sum_x; s.sum_y = s_sum_y;
    s.min_x = s_min_x; s.min_y = s_min_y; s.max_x = s_max_x; s.max_y = s_max_y;
    s.needs_general_path = 0; s.pad1 = 0;
    stats[hyp] = s;
  }
}
