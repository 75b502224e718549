#version 460
// Composes the 8-channel zoomed state of each request of a batch: observed RGB sampled from the
// episode's uploaded image through the zoom window, the target channel (the filled box, or the
// slot's target mask sampled from its reward frame), and the rendered mask and RGB, resolved
// here from the visibility buffer that the renderer wrote for the same request earlier in the
// submission and shaded exactly as ImageExporter shades them (shade.glsl). State pixel
// (i, j) of request n samples the full-image edge point
//   (window.x + (i + 0.5) * window.width / W, window.y + (j + 0.5) * window.height / H)
// and its 8 bytes go to row `slot` of the [capacity][H][W][8] output, as one uvec2 store. With
// kWriteCrops the target mask sampled there (the mask channel's value, whatever channel 3 shows)
// also goes to row `slot` of the [capacity][H][W] target crops: a training label beside the box
// state. One pass, so the rendered channels never go through memory on their own.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_8bit_storage : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#include "gpu_layouts.h"  // ComposeRequestGpu, ComposePush, HypothesisGpu
#include "raster_common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, set = 0, binding = 0) readonly buffer Requests { ComposeRequestGpu requests[]; };
layout(std430, set = 0, binding = 1) readonly buffer Visibility { uvec2 visibility[]; };
layout(std430, set = 0, binding = 2) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(set = 0, binding = 3) uniform sampler2DArray observed;
layout(std430, set = 0, binding = 4) writeonly buffer States { uvec2 states[]; };
layout(std430, set = 0, binding = 5) readonly buffer Targets { uint8_t target_mask[]; };
layout(std430, set = 0, binding = 6) writeonly buffer Crops { uint8_t target_crops[]; };
layout(push_constant) uniform Push { ComposePush pc; };
#define SHADE_FIRST_BINDING 7
#include "shade.glsl"
// Specialisation constants (constant 0 is shade.glsl's): the target channel shows the target mask
// (false: the filled box), and the target crops are written. Constants, not push constants, so
// that the target mask is not sampled for a state that does not show it (docs/engine.md,
// "Fewer fetches, and specialisation constants").
layout(constant_id = 1) const bool kMaskChannel = false;
layout(constant_id = 2) const bool kWriteCrops = false;
// The box channel as the fraction of each state pixel's footprint that the box covers (false: 255
// where the pixel's sample point lies inside), so that its edges keep their sub-pixel position.
layout(constant_id = 3) const bool kBoxCoverage = false;

// The length of [lo, hi] inside [b0, b1], over hi - lo: one axis of a state pixel's box coverage.
float covered_fraction(float lo, float hi, float b0, float b1) {
  return clamp((min(hi, b1) - max(lo, b0)) / (hi - lo), 0.0, 1.0);
}

// Target mask texel (x, y) of slot s as 0 or 1; 0 outside the frame (the frame holds the whole
// target).
float target_texel(uint s, int x, int y) {
  const int tw = int(pc.image.z), th = int(pc.image.w);
  if (x < 0 || y < 0 || x >= tw || y >= th) return 0.0;
  return uint(target_mask[s * uint(tw * th) + uint(y * tw + x)]) != 0u ? 1.0 : 0.0;
}

// The target mask at full-image edge point p, bilinear between frame pixel centres (k + 0.5), so
// its outline keeps sub-pixel position when the state is coarser or finer than the frame.
float target_at(const ComposeRequestGpu r, vec2 p) {
  const vec2 q = (p - r.frame.xy) * (pc.image.zw / r.frame.zw) - 0.5;
  const ivec2 k = ivec2(floor(q));
  const vec2 f = q - vec2(k);
  const uint s = uint(r.slot.x);
  return mix(mix(target_texel(s, k.x, k.y), target_texel(s, k.x + 1, k.y), f.x),
             mix(target_texel(s, k.x, k.y + 1), target_texel(s, k.x + 1, k.y + 1), f.x), f.y);
}

// Workgroup (bx, by, n): block (bx, by) of request n (gpu_layouts.h, kShadeBlock).
void main() {
  const uint W = uint(pc.sizes.x), H = uint(pc.sizes.y), n = gl_WorkGroupID.z;
  if (n >= uint(pc.sizes.z)) return;
  const ComposeRequestGpu r = requests[n];
  const HypothesisGpu h = hyps[n];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  const vec2 pixel_size = r.window.zw / vec2(W, H);  // one state pixel, in image pixels
  const uint x0 = gl_WorkGroupID.x * kShadeBlock, y0 = gl_WorkGroupID.y * kShadeBlock;
  const uint x1 = min(x0 + kShadeBlock, W), y1 = min(y0 + kShadeBlock, H);
  for (uint ty = y0; ty < y1; ty += 8u)
    for (uint tx = x0; tx < x1; tx += 8u) {
      const uint i = tx + gl_LocalInvocationID.x, j = ty + gl_LocalInvocationID.y;
      if (i >= x1 || j >= y1) continue;
      const vec2 p = r.window.xy + (vec2(i, j) + 0.5) * pixel_size;

      // Normalised coordinates put source pixel k's centre at k + 0.5; the sampler's border is black.
      const vec3 rgb = textureLod(observed, vec3(p / pc.image.xy, float(r.slot.x)), 0.0).rgb;
      const uvec3 obs = uvec3(round(clamp(rgb, 0.0, 1.0) * 255.0));
      const uint target_mask_value = kMaskChannel || kWriteCrops ? uint(round(target_at(r, p) * 255.0)) : 0u;
      uint target;
      if (kMaskChannel) {
        target = target_mask_value;
      } else if (kBoxCoverage) {
        // State pixel (i, j) covers [lo, lo + pixel_size], centred on p.
        const vec2 lo = r.window.xy + vec2(i, j) * pixel_size;
        const vec2 b0 = vec2(r.box.xy), b1 = vec2(r.box.xy + r.box.zw);
        const float area = covered_fraction(lo.x, lo.x + pixel_size.x, b0.x, b1.x) *
                           covered_fraction(lo.y, lo.y + pixel_size.y, b0.y, b1.y);
        target = uint(round(area * 255.0));
      } else {
        const bool in_box = all(greaterThanEqual(p, vec2(r.box.xy))) &&
                            all(lessThan(p, vec2(r.box.xy + r.box.zw)));
        target = in_box ? 255u : 0u;
      }

      const uvec2 v = visibility[n * W * H + j * W + i];
      const bool covered = v.x != 0u;
      const uint mask = covered ? 255u : 0u;
      const uvec3 ren = covered ? shade(h, mesh, v.x - 1u, i, j, pc.shading.x, pc.shading.y, pc.light.xyz)
                                : uvec3(0u);
      const uint row_pixel = uint(r.slot.x) * W * H + j * W + i;
      if (kWriteCrops) target_crops[row_pixel] = uint8_t(target_mask_value);
      // Little-endian: byte c of the pixel is bits 8c..8c+7 of its word.
      states[row_pixel] =
          uvec2(obs.r | (obs.g << 8) | (obs.b << 16) | (target << 24),
                ren.r | (ren.g << 8) | (ren.b << 16) | (mask << 24));
    }
}
