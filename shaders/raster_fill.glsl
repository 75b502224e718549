// Coverage of one snapped triangle into the visibility buffer, shared by raster_triangles.comp,
// clip_triangles.comp and raster_large.comp. The including shader declares `visibility`
// (uint64_t[]) and sets raster_base (first word of the hypothesis' raster), W and H.
//
// The coverage rule is triangle_setup.glsl's; depth d = near / Z is interpolated as the plane
// through the three snapped vertices.
//
// Loop budget. llvmpipe (lavapipe) ends a shader's loops after 65,535 iterations in all, counted
// per SIMD vector (one subgroup) over every loop it runs, and carries on as if they had finished
// (docs/engine.md, "Limits"). So no pass may let a subgroup loop more than that, whatever the
// triangles: large triangles are filled in units of at most kUnitSamples samples, one unit per
// invocation (raster_large.comp), and the passes that fill many triangles per invocation count
// what they spend.

const int64_t kOne = 256;   // 8 sub-pixel bits
const int64_t kHalf = 128;  // a pixel's sample sits at its corner + half a pixel

uint raster_base;
int W, H;

struct ScreenVertex {
  int64_t x, y;
  float d;
};

#include "triangle_setup.glsl"

// Triangles whose box holds more samples than this are left to raster_large.comp.
const int kLargeSamples = 4096;
// A unit of raster_large.comp: at most kUnitSamples loop iterations (rows + samples), at most
// kUnitColumns columns wide. The invocations of one subgroup fill units of one triangle, all
// within its unit's shape, so the subgroup loops no longer than one unit takes, except for a
// clipped fan: there up to kMaxPolygon - 2 triangles' units of different shapes may share a
// subgroup, so their units are 8 times smaller (kClippedUnitSamples).
const int kUnitSamples = 16384;
const int kClippedUnitSamples = kUnitSamples / 8;
const int kUnitColumns = 4096;
// The large list: entries (hypothesis | kClippedEntry, triangle); dispatched as
// (min(count, kEntriesPerRow), groups of 64 units of the largest entry, rows of entries).
const uint kClippedEntry = 1u << 31;
const uint kEntriesPerRow = 65535u;  // Vulkan's minimum maxComputeWorkGroupCount

// Loop iterations one invocation spends filling a box (its row loop and its sample loop).
int fill_cost(EdgeSetup e) { return e.rows + e.rows * e.columns; }

// The box cut into units: `segments` column ranges of `unit_columns` (the last shorter) times
// `bands` row ranges of `unit_rows`.
struct UnitPlan {
  int unit_columns, unit_rows, segments, bands;
};

// `samples`: kUnitSamples, or kClippedUnitSamples for the triangles of a clipped fan.
UnitPlan plan_units(EdgeSetup e, int samples) {
  UnitPlan p;
  p.unit_columns = min(e.columns, min(kUnitColumns, samples - 1));
  p.segments = (e.columns + p.unit_columns - 1) / p.unit_columns;
  p.unit_rows = max(1, samples / (p.unit_columns + 1));
  p.bands = (e.rows + p.unit_rows - 1) / p.unit_rows;
  return p;
}

int unit_count(EdgeSetup e, int samples) {
  const UnitPlan p = plan_units(e, samples);
  return p.segments * p.bands;
}

// Fills the samples of box columns [region.x, region.x + region.z) and rows
// [region.y, region.y + region.w). Every sample's edge values and depth are computed as for the
// whole box, so a triangle filled in parts equals the triangle filled at once.
void fill_region(ScreenVertex a, ScreenVertex b, ScreenVertex c, EdgeSetup e, uint triangle, ivec4 region) {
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
  // Depth at the box's first sample and its steps per pixel.
  const float d0 = a.d + gx * float(x0 - a.x) + gy * float(y0 - a.y);
  const float d_dx = gx * 256.0, d_dy = gy * 256.0;
  const uint i0 = uint(region.x), j0 = uint(region.y);
  const uint i1 = i0 + uint(region.z), j1 = j0 + uint(region.w);
  const uint first = raster_base + uint(e.first.y) * uint(W) + uint(e.first.x);
  const i64vec3 start = e.row + e.step_x * int64_t(region.x) + e.step_y * int64_t(region.y);
  if (e.small) {  // the 32-bit loop; the rest take the 64-bit one
    const ivec3 step_x = ivec3(e.step_x), step_y = ivec3(e.step_y);
    ivec3 row = ivec3(start);
    for (uint j = j0; j < j1; ++j) {
      ivec3 w = row;
      for (uint i = i0; i < i1; ++i) {
        if ((w.x | w.y | w.z) >= 0)
          atomicMax(visibility[first + j * uint(W) + i],
                    visibility_word(d0 + d_dx * float(i) + d_dy * float(j), triangle));
        w += step_x;
      }
      row += step_y;
    }
    return;
  }
  i64vec3 row = start;
  for (uint j = j0; j < j1; ++j) {
    i64vec3 w = row;
    for (uint i = i0; i < i1; ++i) {
      if ((w.x | w.y | w.z) >= 0)
        atomicMax(visibility[first + j * uint(W) + i],
                  visibility_word(d0 + d_dx * float(i) + d_dy * float(j), triangle));
      w += e.step_x;
    }
    row += e.step_y;
  }
}

void fill_box(ScreenVertex a, ScreenVertex b, ScreenVertex c, EdgeSetup e, uint triangle) {
  fill_region(a, b, c, e, triangle, ivec4(0, 0, e.columns, e.rows));
}

// Unit `unit` of plan_units(e, samples); nothing when the box has fewer units.
void fill_unit(ScreenVertex a, ScreenVertex b, ScreenVertex c, EdgeSetup e, uint triangle, int unit,
               int samples) {
  const UnitPlan p = plan_units(e, samples);
  if (unit >= p.segments * p.bands) return;
  const int column = (unit % p.segments) * p.unit_columns, row = (unit / p.segments) * p.unit_rows;
  fill_region(a, b, c, e, triangle,
              ivec4(column, row, min(p.unit_columns, e.columns - column), min(p.unit_rows, e.rows - row)));
}

i64vec2 xy(ScreenVertex v) { return i64vec2(v.x, v.y); }

// A vertex projected by transform_vertices.comp.
ScreenVertex unpack(ScreenVertexGpu v) {
  return ScreenVertex(int64_t(v.x), int64_t(v.y), uintBitsToFloat(v.d_bits));
}
