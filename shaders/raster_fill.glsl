// Coverage of one snapped triangle into the visibility buffer, shared by raster_triangles.comp
// and clip_triangles.comp. The including shader declares `visibility` (uint64_t[]) and sets
// raster_base (first word of the hypothesis' raster), W and H.
//
// Exactly the CPU reference's rule (engine/cpu_raster.cpp): pixel (i, j) samples the fixed-point
// point (256 i + 128, 256 j + 128); exact int64 edge functions with the top-left rule; depth
// d = near / Z interpolated as the plane through the three snapped vertices.

const int64_t kOne = 256;   // 8 sub-pixel bits
const int64_t kHalf = 128;  // a pixel's sample sits at its corner + half a pixel

uint raster_base;
int W, H;

struct ScreenVertex {
  int64_t x, y;
  float d;
};

void fill_triangle(ScreenVertex a, ScreenVertex b, ScreenVertex c, uint triangle) {
  const int64_t i0 = max(int64_t(0), (min(a.x, min(b.x, c.x)) - kHalf + kOne - 1) >> 8);
  const int64_t i1 = min(int64_t(W - 1), (max(a.x, max(b.x, c.x)) - kHalf) >> 8);
  const int64_t j0 = max(int64_t(0), (min(a.y, min(b.y, c.y)) - kHalf + kOne - 1) >> 8);
  const int64_t j1 = min(int64_t(H - 1), (max(a.y, max(b.y, c.y)) - kHalf) >> 8);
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
  // Depth at the first sample and its steps per pixel.
  const float d0 = a.d + gx * float(x0 - a.x) + gy * float(y0 - a.y);
  const float d_dx = gx * 256.0, d_dy = gy * 256.0;
  const uint columns = uint(i1 - i0) + 1u, rows = uint(j1 - j0) + 1u;
  // E is linear, so over the box its extremes sit at the corners: when
  // |E(first sample)| + |step_x| (columns - 1) + |step_y| (rows - 1) < 2^31 for all three edges,
  // every value the loop meets fits in 32 bits. That holds for nearly every triangle of a mesh
  // (any of a few pixels), and 32-bit integer vectors are what llvmpipe's SIMD code does well;
  // the rest take the 64-bit loop.
  const int64_t span_x = int64_t(columns - 1u) * kOne, span_y = int64_t(rows - 1u) * kOne;
  const int64_t kLimit = int64_t(1) << 31;
  const bool small = abs(row0) + abs(dy0) * span_x + abs(dx0) * span_y < kLimit &&
                     abs(row1) + abs(dy1) * span_x + abs(dx1) * span_y < kLimit &&
                     abs(row2) + abs(dy2) * span_x + abs(dx2) * span_y < kLimit;
  const uint first = raster_base + uint(j0) * uint(W) + uint(i0);
  if (small) {
    const ivec3 step_x = -ivec3(int(dy0), int(dy1), int(dy2)) * 256;
    const ivec3 step_y = ivec3(int(dx0), int(dx1), int(dx2)) * 256;
    ivec3 row = ivec3(int(row0), int(row1), int(row2));
    for (uint j = 0u; j < rows; ++j) {
      ivec3 w = row;
      for (uint i = 0u; i < columns; ++i) {
        if ((w.x | w.y | w.z) >= 0)
          atomicMax(visibility[first + j * uint(W) + i],
                    visibility_word(d0 + d_dx * float(i) + d_dy * float(j), triangle));
        w += step_x;
      }
      row += step_y;
    }
    return;
  }
  for (uint j = 0u; j < rows; ++j) {
    int64_t w0 = row0, w1 = row1, w2 = row2;
    for (uint i = 0u; i < columns; ++i) {
      if ((w0 | w1 | w2) >= 0)
        atomicMax(visibility[first + j * uint(W) + i],
                  visibility_word(d0 + d_dx * float(i) + d_dy * float(j), triangle));
      w0 -= dy0 * kOne; w1 -= dy1 * kOne; w2 -= dy2 * kOne;
    }
    row0 += dx0 * kOne; row1 += dx1 * kOne; row2 += dx2 * kOne;
  }
}
