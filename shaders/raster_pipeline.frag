#version 460
// Writes the visibility word of each covered pixel (depth = gl_FragCoord.z = near / Z). The
// triangle is gl_PrimitiveID, which counts from 0 in every instance of the draw (and ignores
// firstIndex): the index within the hypothesis' own mesh, as the compute rasteriser writes.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"

layout(location = 0) flat in uint in_hypothesis;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 1) buffer Visibility { uint64_t visibility[]; };
layout(push_constant) uniform Push { RasterPush pc; };

void main() {
  const HypothesisGpu h = hyps[in_hypothesis];
  const ivec2 pixel = ivec2(gl_FragCoord.xy) - h.tile.xy;
  if (any(lessThan(pixel, ivec2(0))) || any(greaterThanEqual(pixel, pc.sizes.xy))) return;
  const uint index = (in_hypothesis * uint(pc.sizes.y) + uint(pixel.y)) * uint(pc.sizes.x) + uint(pixel.x);
  atomicMax(visibility[index], visibility_word(gl_FragCoord.z, uint(gl_PrimitiveID)));
}
