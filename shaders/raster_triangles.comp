#version 460
// The compute rasteriser: one invocation per (triangle, hypothesis), writing the visibility
// buffer with 64-bit atomic max. It implements exactly the CPU reference's rules
// (engine/cpu_raster.h): 8 sub-pixel bits, exact integer edge functions with the top-left rule,
// clipping at Z = near and at a +-2^20 px guard band, reversed depth d = near / Z.
// Why not the fixed-function pipeline: on llvmpipe its triangle setup runs on one thread and
// bounds the batch; this kernel spreads triangles over every core (docs/engine.md).
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#extension GL_EXT_shader_atomic_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 1) readonly buffer Positions { float positions[]; };
layout(std430, set = 0, binding = 2) readonly buffer Indices { uint indices[]; };
layout(std430, set = 0, binding = 3) buffer Visibility { uint64_t visibility[]; };
layout(push_constant) uniform Push { RasterPush pc; };

const int64_t kOne = 256;   // 8 sub-pixel bits
const int64_t kHalf = 128;  // a pixel's sample sits at its corner + half a pixel
const float kGuardBandPx = 1048576.0;
const int kPlaneCount = 5;  // near, x >= -G, x <= G, y >= -G, y <= G
const int kMaxPolygon = 8;

vec4 K;        // fx, fy, cx, cy
float near_z;
uint raster_base;  // first visibility word of this hypothesis
int W, H;

float plane_value(int plane, vec3 p) {
  const float xz = K.x * p.x + (K.z + 0.5) * p.z;
  const float yz = K.y * p.y + (K.w + 0.5) * p.z;
  const float gz = kGuardBandPx * p.z;
  if (plane == 0) return p.z - near_z;
  if (plane == 1) return xz + gz;
  if (plane == 2) return gz - xz;
  if (plane == 3) return yz + gz;
  return gz - yz;
}

uint outcode(vec3 p) {
  uint code = 0u;
  for (int k = 0; k < kPlaneCount; ++k)
    if (plane_value(k, p) < 0.0) code |= 1u << k;
  return code;
}

// Round half away from zero (llvmpipe's util_iround, and the CPU reference).
int64_t snap(float edge_coordinate) {
  const float v = edge_coordinate * 256.0;
  return v >= 0.0 ? int64_t(v + 0.5) : int64_t(v - 0.5);
}

struct ScreenVertex {
  int64_t x, y;
  float d;
};

ScreenVertex to_screen(vec3 p) {
  ScreenVertex s;
  s.x = snap((K.x * p.x / p.z + K.z) + 0.5);
  s.y = snap((K.y * p.y / p.z + K.w) + 0.5);
  s.d = near_z / p.z;
  return s;
}

int64_t floor_div_one(int64_t v) { return v >> 8; }

void fill_triangle(ScreenVertex a, ScreenVertex b, ScreenVertex c, uint triangle) {
  const int64_t i0 = max(int64_t(0), floor_div_one(min(a.x, min(b.x, c.x)) - kHalf + kOne - 1));
  const int64_t i1 = min(int64_t(W - 1), floor_div_one(max(a.x, max(b.x, c.x)) - kHalf));
  const int64_t j0 = max(int64_t(0), floor_div_one(min(a.y, min(b.y, c.y)) - kHalf + kOne - 1));
  const int64_t j1 = min(int64_t(H - 1), floor_div_one(max(a.y, max(b.y, c.y)) - kHalf));
  if (i0 > i1 || j0 > j1) return;
  int64_t area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  if (area2 == 0) return;  // degenerate once snapped
  if (area2 < 0) {         // no culling: both windings drawn
    ScreenVertex t = b; b = c; c = t;
    area2 = -area2;
  }
  const int64_t x0 = i0 * kOne + kHalf, y0 = j0 * kOne + kHalf;
  // Edge functions E(p) = (b - a) x (p - a) at the first sample, -1 on edges that are neither
  // top (dy == 0, dx > 0) nor left (dy < 0), so that E >= 0 applies the top-left rule.
  const int64_t dx0 = c.x - b.x, dy0 = c.y - b.y;
  const int64_t dx1 = a.x - c.x, dy1 = a.y - c.y;
  const int64_t dx2 = b.x - a.x, dy2 = b.y - a.y;
  int64_t row0 = dx0 * (y0 - b.y) - dy0 * (x0 - b.x) - ((dy0 < 0 || (dy0 == 0 && dx0 > 0)) ? 0 : 1);
  int64_t row1 = dx1 * (y0 - c.y) - dy1 * (x0 - c.x) - ((dy1 < 0 || (dy1 == 0 && dx1 > 0)) ? 0 : 1);
  int64_t row2 = dx2 * (y0 - a.y) - dy2 * (x0 - a.x) - ((dy2 < 0 || (dy2 == 0 && dx2 > 0)) ? 0 : 1);
  // d is affine in screen space: the plane through the three snapped vertices.
  const float bx = float(b.x - a.x), by = float(b.y - a.y);
  const float cx = float(c.x - a.x), cy = float(c.y - a.y);
  const float inv_area2 = 1.0 / float(area2);
  const float gx = ((b.d - a.d) * cy - (c.d - a.d) * by) * inv_area2;
  const float gy = ((c.d - a.d) * bx - (b.d - a.d) * cx) * inv_area2;
  for (int64_t j = j0; j <= j1; ++j) {
    int64_t w0 = row0, w1 = row1, w2 = row2;
    for (int64_t i = i0; i <= i1; ++i) {
      if ((w0 | w1 | w2) >= 0) {
        const float d = a.d + gx * float(i * kOne + kHalf - a.x) + gy * float(j * kOne + kHalf - a.y);
        atomicMax(visibility[raster_base + uint(j) * uint(W) + uint(i)], visibility_word(d, triangle));
      }
      w0 -= dy0 * kOne; w1 -= dy1 * kOne; w2 -= dy2 * kOne;
    }
    row0 += dx0 * kOne; row1 += dx1 * kOne; row2 += dx2 * kOne;
  }
}

// Sutherland-Hodgman against the planes in `planes`, then a fan of the convex result. The
// crossing is always interpolated from the kept vertex, so shared edges clip identically.
void draw_clipped(vec3 p0, vec3 p1, vec3 p2, uint planes, uint triangle) {
  vec3 poly[kMaxPolygon];
  vec3 next[kMaxPolygon];
  poly[0] = p0; poly[1] = p1; poly[2] = p2;
  int n = 3;
  for (int k = 0; k < kPlaneCount && n >= 3; ++k) {
    if ((planes & (1u << k)) == 0u) continue;
    int m = 0;
    for (int v = 0; v < n; ++v) {
      const vec3 p = poly[v];
      const vec3 q = poly[(v + 1) % n];
      const float fp = plane_value(k, p), fq = plane_value(k, q);
      if (fp >= 0.0) next[m++] = p;
      if ((fp >= 0.0) != (fq >= 0.0))
        next[m++] = fp >= 0.0 ? p + (q - p) * (fp / (fp - fq)) : q + (p - q) * (fq / (fq - fp));
    }
    n = m;
    for (int v = 0; v < n; ++v) poly[v] = next[v];
  }
  if (n < 3) return;
  const ScreenVertex s0 = to_screen(poly[0]);
  ScreenVertex prev = to_screen(poly[1]);
  for (int v = 2; v < n; ++v) {
    const ScreenVertex cur = to_screen(poly[v]);
    fill_triangle(s0, prev, cur, triangle);
    prev = cur;
  }
}

vec3 position(uint v) { return vec3(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]); }

void main() {
  const uint triangle = gl_GlobalInvocationID.x;
  if (triangle >= uint(pc.counts.x)) return;
  const uint hyp = gl_WorkGroupID.y;
  const HypothesisGpu h = hyps[hyp];
  K = h.intrinsics;
  near_z = pc.params.x;
  W = pc.sizes.x;
  H = pc.sizes.y;
  raster_base = hyp * uint(W) * uint(H);
  const vec3 p0 = to_camera(h, position(indices[3u * triangle]));
  const vec3 p1 = to_camera(h, position(indices[3u * triangle + 1u]));
  const vec3 p2 = to_camera(h, position(indices[3u * triangle + 2u]));
  const uint o0 = outcode(p0), o1 = outcode(p1), o2 = outcode(p2);
  if ((o0 & o1 & o2) != 0u) return;  // wholly beyond one plane (e.g. behind the camera)
  if ((o0 | o1 | o2) == 0u)
    fill_triangle(to_screen(p0), to_screen(p1), to_screen(p2), triangle);
  else
    draw_clipped(p0, p1, p2, o0 | o1 | o2, triangle);
}
