#version 460
// Resolves the visibility buffer into contiguous, hypothesis-major batch buffers
// ([N][H][W] mask bytes, [N][H][W] camera-Z depth in mm, [N][H][W][3] RGB bytes), so a caller
// sees the whole batch as one array. Colour is shaded here from the visible triangle
// (shade.glsl).
// Image n goes to slot first_slot + n, which also lets a render of target poses write straight
// into the target set. A dispatch covers hypotheses first .. first + count - 1 of the batch, so
// that several dispatches of one batch can each shade theirs under their own light.
// Each hypothesis reads the attributes of its own mesh of the table (HypothesisGpu::tile.z); a
// textured mesh samples its own layer of the table's texture array.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_8bit_storage : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, set = 0, binding = 0) readonly buffer Visibility { uvec2 visibility[]; };
layout(std430, set = 0, binding = 1) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Masks { uint8_t mask_out[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Depths { float depth_out[]; };
layout(std430, set = 0, binding = 4) writeonly buffer Colors { uint8_t color_out[]; };
layout(push_constant) uniform Push { ExportPush pc; };
#define SHADE_FIRST_BINDING 5
#include "shade.glsl"
// Specialisation constants (constant 0 is shade.glsl's): which outputs the exporter writes
// (engine/image_export.h's ExportSelection). Constants, so that an exporter of masks shades
// nothing (docs/engine.md, "Fewer fetches, and specialisation constants").
layout(constant_id = 1) const bool kWriteMask = true;
layout(constant_id = 2) const bool kWriteDepth = true;
layout(constant_id = 3) const bool kWriteColor = true;

// Workgroup (bx, by, k): block (bx, by) of hypothesis pc.first.x + k (kShadeBlock, gpu_layouts.h).
void main() {
  const uint W = uint(pc.sizes.x), H = uint(pc.sizes.y);
  if (gl_WorkGroupID.z >= uint(pc.sizes.z)) return;
  const uint n = uint(pc.first.x) + gl_WorkGroupID.z;
  const HypothesisGpu h = hyps[n];
  const MeshEntryGpu mesh = meshes[h.tile.z];
  const uint x0 = gl_WorkGroupID.x * kShadeBlock, y0 = gl_WorkGroupID.y * kShadeBlock;
  const uint x1 = min(x0 + kShadeBlock, W), y1 = min(y0 + kShadeBlock, H);
  for (uint ty = y0; ty < y1; ty += 8u)
    for (uint tx = x0; tx < x1; tx += 8u) {
      const uint x = tx + gl_LocalInvocationID.x, y = ty + gl_LocalInvocationID.y;
      if (x >= x1 || y >= y1) continue;
      const uvec2 v = visibility[n * W * H + y * W + x];
      const bool covered = v.x != 0u;
      const uint pixel = (uint(pc.sizes.w) + n) * W * H + y * W + x;
      if (kWriteMask) mask_out[pixel] = uint8_t(covered ? 255u : 0u);
      if (kWriteDepth) depth_out[pixel] = covered ? pc.params.x / uintBitsToFloat(v.y) : 0.0;
      if (kWriteColor) {
        const uvec3 rgb = covered ? shade(h, mesh, v.x - 1u, x, y, pc.params.y, pc.params.z, pc.light.xyz)
                                  : uvec3(0u);
        color_out[3u * pixel + 0u] = uint8_t(rgb.r);
        color_out[3u * pixel + 1u] = uint8_t(rgb.g);
        color_out[3u * pixel + 2u] = uint8_t(rgb.b);
      }
    }
}
