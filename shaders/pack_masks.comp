#version 460
// Target masks (bytes, nonzero = inside) into bit masks (layout: shaders/gpu_layouts.h), so that
// silhouette_stats.comp reads 32 pixels of a target with one load. One invocation per word.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_8bit_storage : require
#include "gpu_layouts.h"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Pixels { uint8_t pixels[]; };
layout(std430, set = 0, binding = 1) writeonly buffer Bits { uint bits[]; };
layout(push_constant) uniform Push { PackPush pc; };

void main() {
  const uint W = uint(pc.sizes.x), H = uint(pc.sizes.y), words = uint(pc.sizes.z);
  const uint k = gl_GlobalInvocationID.x;  // word within the packed slots
  if (k >= uint(pc.counts.x) * H * words) return;
  const uint slot = uint(pc.sizes.w) + k / (H * words);
  const uint row = (k / words) % H, x0 = 32u * (k % words);
  const uint base = (slot * H + row) * W;
  uint word = 0u;
  for (uint b = 0u; b < 32u && x0 + b < W; ++b)
    if (uint(pixels[base + x0 + b]) != 0u) word |= 1u << b;
  bits[slot * H * words + k % (H * words)] = word;
}
