// Coverage set-up of one snapped triangle, for raster_fill.glsl (per pixel, with depth, any
// triangle: setup_edges; triangles under 128 px across: setup_edges32 and fill_box32, the raster
// pass's) and silhouette_stats.comp (row spans into a bit mask, setup_edges32), so that all apply
// exactly the CPU reference's rule
// (engine/cpu_raster.cpp): pixel (i, j) samples the fixed-point point (256 i + 128, 256 j + 128);
// exact integer edge functions with the top-left rule; no culling (silhouette_stats.comp skips one
// winding of a closed surface, which changes no sample: engine/silhouette_order.h).

struct EdgeSetup {
  ivec2 first;          // the box's first sample: column, row
  int columns, rows;    // samples of the box (clamped to the raster)
  i64vec3 row;          // E_e at the first sample, -1 on edges that are neither top nor left
  i64vec3 step_x;       // E_e's change per sample along a row
  i64vec3 step_y;       // and down a column
  bool small;           // every E_e over the box fits in 32 bits
  bool swapped;         // b and c were swapped to make the winding positive
};

// llvmpipe ends a SIMD vector's (a subgroup's) loops after 65,535 iterations in all
// (raster_fill.glsl, "Loop budget"); the passes keep 60,000, a margin below it. A subgroup runs
// a loop as long as its longest lane, so its iterations are at most the sum of its lanes' own:
// each invocation may spend an equal share of what is left after the `reserved` iterations of
// the loops all lanes run together.
const int kLoopBudget = 60000;
int loop_share(int reserved, uint subgroup_size) { return (kLoopBudget - reserved) / int(subgroup_size); }

// The samples (i0, j0) - (i1, j1) of a W x H raster that the box of a, b, c holds (pixel i's
// sample at 256 i + 128); empty when i0 > i1 or j0 > j1. Coordinates: edge coordinates x 256,
// |x|, |y| < 2^28, so 32 bits hold every value here.
ivec4 sample_box(ivec2 a, ivec2 b, ivec2 c, int W, int H) {
  const ivec2 lo = min(a, min(b, c)), hi = max(a, max(b, c));
  return ivec4(max(ivec2(0), (lo - 128 + 255) >> 8), min(ivec2(W - 1, H - 1), (hi - 128) >> 8));
}

// E >= 0 with this bias subtracted applies the top-left rule to edges of (dx, dy): no bias on
// top (dy == 0, dx > 0) and left (dy < 0) edges, 1 on the others. |dx|, |dy| < 2^31.
ivec3 top_left_bias(ivec3 dx, ivec3 dy) {
  const ivec3 top_left = ivec3(lessThan(dy, ivec3(0))) | (ivec3(equal(dy, ivec3(0))) & ivec3(greaterThan(dx, ivec3(0))));
  return 1 - top_left;
}

// False when the triangle covers no sample of a W x H raster (outside it, or degenerate once
// snapped). Coordinates: edge coordinates x 256, |x|, |y| < 2^28.
bool setup_edges(i64vec2 a, i64vec2 b, i64vec2 c, int W, int H, out EdgeSetup s) {
  const ivec4 box = sample_box(ivec2(a), ivec2(b), ivec2(c), W, H);
  if (box.x > box.z || box.y > box.w) return false;  // most triangles of a full mesh: no sample at all
  int64_t area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  if (area2 == 0) return false;
  s.swapped = area2 < 0;  // no culling: both windings drawn
  if (s.swapped) {
    const i64vec2 t = b; b = c; c = t;
  }
  const i64vec2 p0 = i64vec2(box.xy) * 256 + 128;
  // E_e(p) = (end - start) x (p - start) for edges b->c, c->a, a->b, less the top-left bias.
  const i64vec3 dx = i64vec3(c.x - b.x, a.x - c.x, b.x - a.x);
  const i64vec3 dy = i64vec3(c.y - b.y, a.y - c.y, b.y - a.y);
  const i64vec2 start[3] = i64vec2[3](b, c, a);
  const i64vec3 bias = i64vec3(top_left_bias(ivec3(dx), ivec3(dy)));
  for (int e = 0; e < 3; ++e)
    s.row[e] = dx[e] * (p0.y - start[e].y) - dy[e] * (p0.x - start[e].x) - bias[e];
  s.step_x = -dy * 256;
  s.step_y = dx * 256;
  s.first = box.xy;
  s.columns = box.z - box.x + 1;
  s.rows = box.w - box.y + 1;
  // E is linear, so over the box its extremes sit at the corners: when
  // |E(first sample)| + |step_x| (columns - 1) + |step_y| (rows - 1) < 2^31 for all three edges,
  // every value a loop meets fits in 32 bits. That holds for nearly every triangle of a mesh
  // (any of a few pixels), and 32-bit integer vectors are what llvmpipe's SIMD code does well.
  const i64vec3 bound = abs(s.row) + abs(s.step_x) * int64_t(s.columns - 1) + abs(s.step_y) * int64_t(s.rows - 1);
  const int64_t kLimit = int64_t(1) << 31;
  s.small = bound.x < kLimit && bound.y < kLimit && bound.z < kLimit;
  return true;
}

// setup_edges in 32-bit integers, for triangles whose box is under 128 px both ways; the same
// rule and the same values. Every sample of the box and every vertex lie within the triangle's
// box [lo, hi], so each factor of E_e = dx (p.y - start.y) - dy (p.x - start.x) - bias is at most
// the box's extent: |E_e| <= 2 (2^15 - 1)^2 + 1 < 2^31 at every sample, and so are the doubled
// area and |step_x|, |step_y| (at most 256 (2^15 - 1)). No 64-bit operation is left: llvmpipe
// emulates 64-bit vectors, and it runs every branch of a shader whichever lanes take it, so a
// 64-bit fallback beside this would cost every triangle its price.
struct EdgeSetup32 {
  ivec2 first;        // the box's first sample: column, row
  int columns, rows;  // samples of the box (clamped to the raster)
  ivec3 row;          // E_e at the first sample, -1 on edges that are neither top nor left
  ivec3 step_x;       // E_e's change per sample along a row
  ivec3 step_y;       // and down a column
  bool swapped;       // b and c were swapped to make the winding positive
};

const int kNoSamples = 0;  // outside the raster, or degenerate once snapped
const int kSetUp = 1;
const int kTooLarge = 2;   // its box holds samples but is 128 px or more across: setup_edges
                           // takes any triangle

// Coordinates: edge coordinates x 256, |x|, |y| < 2^28.
// With kTooLarge, s.first, s.columns and s.rows are set (the box, as setup_edges has it).
int setup_edges32(ivec2 a, ivec2 b, ivec2 c, int W, int H, out EdgeSetup32 s) {
  const ivec4 box = sample_box(a, b, c, W, H);
  if (box.x > box.z || box.y > box.w) return kNoSamples;
  s.first = box.xy;
  s.columns = box.z - box.x + 1;
  s.rows = box.w - box.y + 1;
  if (any(greaterThanEqual(max(a, max(b, c)) - min(a, min(b, c)), ivec2(32768)))) return kTooLarge;
  const int area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  if (area2 == 0) return kNoSamples;
  s.swapped = area2 < 0;
  if (s.swapped) {  // no culling: both windings drawn
    const ivec2 t = b; b = c; c = t;
  }
  const ivec2 p0 = box.xy * 256 + 128;
  const ivec3 dx = ivec3(c.x - b.x, a.x - c.x, b.x - a.x);
  const ivec3 dy = ivec3(c.y - b.y, a.y - c.y, b.y - a.y);
  const ivec3 start_x = ivec3(b.x, c.x, a.x), start_y = ivec3(b.y, c.y, a.y);
  s.row = dx * (p0.y - start_y) - dy * (p0.x - start_x) - top_left_bias(dx, dy);
  s.step_x = -dy * 256;
  s.step_y = dx * 256;
  return kSetUp;
}
