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

// Loop iterations one invocation spends filling a box of `columns` x `rows` samples (its row loop
// and its sample loop).
int fill_cost(int columns, int rows) { return rows + rows * columns; }
int fill_cost(EdgeSetup e) { return fill_cost(e.columns, e.rows); }

// The box cut into units: `segments` column ranges of `unit_columns` (the last shorter) times
// `bands` row ranges of `unit_rows`.
struct UnitPlan {
  int unit_columns, unit_rows, segments, bands;
};

// A box of `columns` x `rows` samples; `samples`: kUnitSamples, or kClippedUnitSamples for the
// triangles of a clipped fan.
UnitPlan plan_units(int columns, int rows, int samples) {
  UnitPlan p;
  p.unit_columns = min(columns, min(kUnitColumns, samples - 1));
  p.segments = (columns + p.unit_columns - 1) / p.unit_columns;
  p.unit_rows = max(1, samples / (p.unit_columns + 1));
  p.bands = (rows + p.unit_rows - 1) / p.unit_rows;
  return p;
}

int unit_count(int columns, int rows, int samples) {
  const UnitPlan p = plan_units(columns, rows, samples);
  return p.segments * p.bands;
}
int unit_count(EdgeSetup e, int samples) { return unit_count(e.columns, e.rows, samples); }

// The depth plane through three snapped vertices a, b, c (b - a, c - a as floats; area2 their
// doubled area, positive): d at the box's first sample (x0, y0) and its steps per pixel. One
// implementation for the 64-bit and the 32-bit fill, so that both give the same floats.
vec3 depth_plane(float ad, float bd, float cd, vec2 ba, vec2 ca, float area2, vec2 first_minus_a) {
  const float inv_area2 = 1.0 / area2;
  const float gx = ((bd - ad) * ca.y - (cd - ad) * ba.y) * inv_area2;
  const float gy = ((cd - ad) * ba.x - (bd - ad) * ca.x) * inv_area2;
  return vec3(ad + gx * first_minus_a.x + gy * first_minus_a.y, gx * 256.0, gy * 256.0);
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
  // Depth at the box's first sample and its steps per pixel.
  const vec3 plane = depth_plane(a.d, b.d, c.d, vec2(float(b.x - a.x), float(b.y - a.y)),
                                 vec2(float(c.x - a.x), float(c.y - a.y)), float(area2),
                                 vec2(float(x0 - a.x), float(y0 - a.y)));
  const float d0 = plane.x, d_dx = plane.y, d_dy = plane.z;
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
  const UnitPlan p = plan_units(e.columns, e.rows, samples);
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

// A projected vertex's snapped position (edge coordinates x 256) as 32-bit integers.
ivec2 xy32(ScreenVertexGpu v) { return ivec2(v.x, v.y); }

// fill_box in 32-bit integers, for a triangle set up by setup_edges32 (box under 128 px both
// ways): the same samples and the same depth floats (depth_plane) as fill_box, with no 64-bit
// operation but the visibility word's atomic. v0, v1, v2: its projected vertices, in the order
// given to setup_edges32.
void fill_box32(ScreenVertexGpu v0, ScreenVertexGpu v1, ScreenVertexGpu v2, EdgeSetup32 e, uint triangle) {
  ivec2 a = xy32(v0), b = xy32(v1), c = xy32(v2);
  float ad = uintBitsToFloat(v0.d_bits), bd = uintBitsToFloat(v1.d_bits), cd = uintBitsToFloat(v2.d_bits);
  int area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  if (area2 < 0) {  // setup_edges32 swapped b and c; the depth plane uses the same order
    const ivec2 t = b; b = c; c = t;
    const float td = bd; bd = cd; cd = td;
    area2 = -area2;
  }
  const ivec2 p0 = e.first * 256 + 128;
  const vec3 plane = depth_plane(ad, bd, cd, vec2(b - a), vec2(c - a), float(area2), vec2(p0 - a));
  const uint first = raster_base + uint(e.first.y) * uint(W) + uint(e.first.x);
  ivec3 row = e.row;
  for (int j = 0; j < e.rows; ++j) {
    ivec3 w = row;
    for (int i = 0; i < e.columns; ++i) {
      if ((w.x | w.y | w.z) >= 0)
        atomicMax(visibility[first + uint(j) * uint(W) + uint(i)],
                  visibility_word(plane.x + plane.y * float(i) + plane.z * float(j), triangle));
      w += e.step_x;
    }
    row += e.step_y;
  }
}
