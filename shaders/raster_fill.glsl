// Coverage of one snapped triangle into the visibility buffer, shared by raster_triangles.comp
// and clip_triangles.comp. The including shader declares `visibility` (uint64_t[]) and sets
// raster_base (first word of the hypothesis' raster), W and H.
//
// The coverage rule is triangle_setup.glsl's; depth d = near / Z is interpolated as the plane
// through the three snapped vertices.

const int64_t kOne = 256;   // 8 sub-pixel bits
const int64_t kHalf = 128;  // a pixel's sample sits at its corner + half a pixel

uint raster_base;
int W, H;

struct ScreenVertex {
  int64_t x, y;
  float d;
};

#include "triangle_setup.glsl"

void fill_triangle(ScreenVertex a, ScreenVertex b, ScreenVertex c, uint triangle) {
  EdgeSetup e;
  if (!setup_edges(i64vec2(a.x, a.y), i64vec2(b.x, b.y), i64vec2(c.x, c.y), W, H, e)) return;
  if (e.swapped) {  // the depth plane below uses the same vertex order as the edges
    ScreenVertex t = b; b = c; c = t;
  }
  const int64_t area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  const int64_t x0 = int64_t(e.first.x) * kOne + kHalf, y0 = int64_t(e.first.y) * kOne + kHalf;
  // d is affine in screen space: the plane through the three snapped vertices.
  const float bx = float(b.x - a.x), by = float(b.y - a.y);
  const float cx = float(c.x - a.x), cy = float(c.y - a.y);
  const float inv_area2 = 1.0 / float(area2);
  const float gx = ((b.d - a.d) * cy - (c.d - a.d) * by) * inv_area2;
  const float gy = ((c.d - a.d) * bx - (b.d - a.d) * cx) * inv_area2;
  // Depth at the first sample and its steps per pixel.
  const float d0 = a.d + gx * float(x0 - a.x) + gy * float(y0 - a.y);
  const float d_dx = gx * 256.0, d_dy = gy * 256.0;
  const uint columns = uint(e.columns), rows = uint(e.rows);
  const uint first = raster_base + uint(e.first.y) * uint(W) + uint(e.first.x);
  if (e.small) {  // the 32-bit loop; the rest take the 64-bit one
    const ivec3 step_x = ivec3(e.step_x), step_y = ivec3(e.step_y);
    ivec3 row = ivec3(e.row);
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
  i64vec3 row = e.row;
  for (uint j = 0u; j < rows; ++j) {
    i64vec3 w = row;
    for (uint i = 0u; i < columns; ++i) {
      if ((w.x | w.y | w.z) >= 0)
        atomicMax(visibility[first + j * uint(W) + i],
                  visibility_word(d0 + d_dx * float(i) + d_dy * float(j), triangle));
      w += e.step_x;
    }
    row += e.step_y;
  }
}
