// CPU reference rasteriser. Conventions are spelled out in cpu_raster.h; the implementation
// choices that matter for matching the GPU bit for bit are:
//  - Vertices go to camera space in double, are projected once per hypothesis to edge
//    coordinates x_edge = (fx X / Z + cx) + 0.5 and snapped with round-half-away-from-zero to
//    1/256 pixel (llvmpipe's util_iround on x86-64). Pixel (i, j) samples the fixed-point point
//    (256 i + 128, 256 j + 128).
//  - Coverage is decided by three int64 edge functions, exactly; the top-left rule is the usual
//    "-1 bias on edges that are neither top nor left, then test E >= 0".
//  - Clipping happens only for triangles that need it: against Z = near, and against a guard band
//    of +-2^20 pixels that keeps fixed-point values small enough for int64 products. Both are
//    planes through camera space, so one Sutherland-Hodgman pass in camera space does both.
#include "engine/cpu_raster.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "engine/parallel_for.h"

namespace posefree {
namespace {

// 8 sub-pixel bits, as llvmpipe and most GPUs snap vertices.
constexpr int kSubpixelBits = 8;
constexpr int64_t kOne = int64_t(1) << kSubpixelBits;
constexpr int64_t kHalf = kOne / 2;  // offset of a pixel's sample from its corner

// Projected coordinates stay within +-kGuardBandPx (clipped there when they would not), so
// fixed-point coordinates are below 2^28, their differences below 2^29 and every edge-function
// product below 2^58: far from int64 overflow.
constexpr double kGuardBandPx = double(1 << 20);
// Largest raster side; keeps every sample well inside the guard band.
constexpr int kMaxRasterSide = 1 << 16;

// Clip planes, one bit each in a vertex's outcode. A plane's value (plane_value) is linear in the
// camera-space point and >= 0 on the kept side.
constexpr int kPlaneCount = 5;                  // near, x >= -G, x <= G, y >= -G, y <= G
constexpr uint8_t kInvalid = 1 << kPlaneCount;  // non-finite vertex: its triangles are not drawn
constexpr int kMaxPolygon = 3 + kPlaneCount;    // each plane adds at most one vertex

// One hypothesis' projection.
struct Camera {
  double fx, fy, cx, cy;
  double near;
};

// A vertex after projection and snapping: fixed-point edge coordinates and d = near / Z.
struct ScreenVertex {
  int64_t x, y;
  double d;
};

// The images of one hypothesis. While drawing, `depth` holds d = near / Z (0 = empty).
struct Raster {
  int width, height;
  uint8_t* mask;
  float* depth;  // null when depth is not requested
};

// Reused per worker thread across hypotheses so that no hypothesis allocates.
struct Scratch {
  std::vector<glm::dvec3> camera;
  std::vector<uint8_t> outcode;
  std::vector<ScreenVertex> screen;  // valid where outcode == 0
  explicit Scratch(size_t n) : camera(n), outcode(n), screen(n) {}
};

// One Scratch per worker, each for the largest mesh.
std::vector<Scratch> worker_scratch(std::span<const Mesh> meshes, int threads) {
  size_t vertices = 0;
  for (const Mesh& mesh : meshes) vertices = std::max(vertices, mesh.positions.size());
  return std::vector<Scratch>(size_t(threads), Scratch(vertices));
}

// Homogeneous form of the planes: x_edge * Z = fx X + (cx + 0.5) Z is linear in the point (the
// form the renderer's clip distances use), so the guard band is clipped like the near plane.
double plane_value(int plane, const Camera& c, const glm::dvec3& p) {
  const double xz = c.fx * p.x + (c.cx + 0.5) * p.z;
  const double yz = c.fy * p.y + (c.cy + 0.5) * p.z;
  const double gz = kGuardBandPx * p.z;
  switch (plane) {
    case 0: return p.z - c.near;
    case 1: return xz + gz;
    case 2: return gz - xz;
    case 3: return yz + gz;
    default: return gz - yz;
  }
}

uint8_t outcode(const Camera& c, const glm::dvec3& p) {
  if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) return kInvalid;
  uint8_t code = 0;
  for (int k = 0; k < kPlaneCount; ++k)
    if (plane_value(k, c, p) < 0) code |= uint8_t(1 << k);
  return code;
}

// Round half away from zero, as llvmpipe's util_iround does on x86-64; inline because libm's
// llround is a call per coordinate.
int64_t snap(double edge_coordinate) {
  const double v = edge_coordinate * kOne;
  return v >= 0 ? int64_t(v + 0.5) : int64_t(v - 0.5);
}

// Only for points on the kept side of every plane (Z >= near, inside the guard band).
ScreenVertex to_screen(const Camera& c, const glm::dvec3& p) {
  const double x_edge = (c.fx * p.x / p.z + c.cx) + 0.5;
  const double y_edge = (c.fy * p.y / p.z + c.cy) + 0.5;
  return {snap(x_edge), snap(y_edge), c.near / p.z};
}

// Edge function E(p) = (b - a) x (p - a) of the directed edge a -> b, positive inside for the
// orientation fill_triangle normalises to, kept incrementally over the pixel grid.
struct Edge {
  int64_t row;     // value at the current row's first sample, fill-rule bias included
  int64_t step_x;  // change per pixel to the right
  int64_t step_y;  // change per row down
};

// (x0, y0) is the first sample visited. With interior E > 0 (clockwise on the y-down screen),
// a top edge runs in +x (dy == 0, dx > 0) and a left edge runs upwards (dy < 0). A sample exactly
// on any other edge (E == 0) must fail the E >= 0 test, hence their -1.
Edge make_edge(const ScreenVertex& a, const ScreenVertex& b, int64_t x0, int64_t y0) {
  const int64_t dx = b.x - a.x, dy = b.y - a.y;
  const bool top_left = dy < 0 || (dy == 0 && dx > 0);
  return {dx * (y0 - a.y) - dy * (x0 - a.x) - (top_left ? 0 : 1), -dy * kOne, dx * kOne};
}

// Floor division by 256 (arithmetic shift rounds towards -infinity, also for negatives).
int64_t floor_div_one(int64_t v) { return v >> kSubpixelBits; }

// What both fills start from: the pixels whose sample lies within the vertices' extent
// (clamped to the raster), the doubled area (made positive) and the three edge functions at the
// box's first sample.
struct Coverage {
  int64_t i0, i1, j0, j1;
  int64_t area2;
  Edge e0, e1, e2;
};

// False when the triangle covers no sample (outside the raster, or degenerate once snapped).
// There is no culling: a triangle of negative winding gets b and c swapped, to the orientation
// the edges assume. Forced inline: as a call it cost the span fill 7% of its rate (measured).
[[gnu::always_inline]] inline bool set_up_coverage(const ScreenVertex& a, ScreenVertex& b, ScreenVertex& c, int width,
                                                   int height, Coverage& t) {
  t.i0 = std::max<int64_t>(0, floor_div_one(std::min({a.x, b.x, c.x}) - kHalf + kOne - 1));
  t.i1 = std::min<int64_t>(width - 1, floor_div_one(std::max({a.x, b.x, c.x}) - kHalf));
  t.j0 = std::max<int64_t>(0, floor_div_one(std::min({a.y, b.y, c.y}) - kHalf + kOne - 1));
  t.j1 = std::min<int64_t>(height - 1, floor_div_one(std::max({a.y, b.y, c.y}) - kHalf));
  if (t.i0 > t.i1 || t.j0 > t.j1) return false;
  t.area2 = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  if (t.area2 == 0) return false;
  if (t.area2 < 0) {
    std::swap(b, c);
    t.area2 = -t.area2;
  }
  const int64_t x0 = t.i0 * kOne + kHalf, y0 = t.j0 * kOne + kHalf;
  t.e0 = make_edge(b, c, x0, y0), t.e1 = make_edge(c, a, x0, y0), t.e2 = make_edge(a, b, x0, y0);
  return true;
}

template <bool kDepth>
void fill_triangle(ScreenVertex a, ScreenVertex b, ScreenVertex c, const Raster& r) {
  Coverage t;
  if (!set_up_coverage(a, b, c, r.width, r.height, t)) return;
  const int64_t i0 = t.i0, i1 = t.i1, j0 = t.j0, j1 = t.j1;
  const int64_t x0 = i0 * kOne + kHalf, y0 = j0 * kOne + kHalf;
  Edge e0 = t.e0, e1 = t.e1, e2 = t.e2;

  // d is affine in screen space: its plane through the three snapped vertices.
  double d_row = 0, d_step_x = 0, d_step_y = 0;
  if constexpr (kDepth) {
    const double bx = double(b.x - a.x), by = double(b.y - a.y);
    const double cx = double(c.x - a.x), cy = double(c.y - a.y);
    const double inv_area2 = 1.0 / double(t.area2);
    const double gx = ((b.d - a.d) * cy - (c.d - a.d) * by) * inv_area2;
    const double gy = ((c.d - a.d) * bx - (b.d - a.d) * cx) * inv_area2;
    d_row = a.d + gx * double(x0 - a.x) + gy * double(y0 - a.y);
    d_step_x = gx * kOne;
    d_step_y = gy * kOne;
  }

  for (int64_t j = j0; j <= j1; ++j) {
    uint8_t* mask_row = r.mask + j * r.width;
    float* depth_row = kDepth ? r.depth + j * r.width : nullptr;
    int64_t w0 = e0.row, w1 = e1.row, w2 = e2.row;
    double d = d_row;
    for (int64_t i = i0; i <= i1; ++i) {
      // Sign bit of the OR: no edge function is negative. Selecting rather than branching, as
      // the outcome is erratic on the few-pixel triangles typical of a full mesh.
      const bool inside = (w0 | w1 | w2) >= 0;
      mask_row[i] = inside ? uint8_t(255) : mask_row[i];
      if constexpr (kDepth) {
        const float kept = depth_row[i];
        depth_row[i] = inside ? std::max(kept, float(d)) : kept;
      }
      w0 += e0.step_x;
      w1 += e1.step_x;
      w2 += e2.step_x;
      if constexpr (kDepth) d += d_step_x;
    }
    e0.row += e0.step_y;
    e1.row += e1.step_y;
    e2.row += e2.step_y;
    if constexpr (kDepth) d_row += d_step_y;
  }
}

// A silhouette as a bit mask: bit x % 32 of word y * words_per_row + x / 32 is pixel (x, y).
struct BitRaster {
  int width, height, words_per_row;
  uint32_t* words;
};

// The samples [i0, i1] of a row where the edge function w + i step (i counted from i0) is >= 0,
// intersected into [lo, hi]: a lower bound for a rising edge, an upper one for a falling edge,
// all or nothing for a level one. Exact integer division: measured, a double estimate settled by
// evaluating the edge function beside it ran at half the rate.
void clip_span(int64_t w, int64_t step, int64_t& lo, int64_t& hi) {
  if (step > 0) {
    if (w < 0) lo = std::max(lo, (-w + step - 1) / step);
  } else if (step < 0) {
    hi = w < 0 ? -1 : std::min(hi, w / -step);
  } else if (w < 0) {
    hi = -1;
  }
}

// fill_triangle's coverage, solved per row instead of tested per pixel, OR-ed into a bit mask.
void fill_spans(ScreenVertex a, ScreenVertex b, ScreenVertex c, const BitRaster& r) {
  Coverage t;
  if (!set_up_coverage(a, b, c, r.width, r.height, t)) return;
  const int64_t i0 = t.i0, i1 = t.i1, j0 = t.j0, j1 = t.j1;
  Edge e0 = t.e0, e1 = t.e1, e2 = t.e2;
  for (int64_t j = j0; j <= j1; ++j) {
    int64_t lo = 0, hi = i1 - i0;
    clip_span(e0.row, e0.step_x, lo, hi);
    clip_span(e1.row, e1.step_x, lo, hi);
    clip_span(e2.row, e2.step_x, lo, hi);
    if (lo <= hi) {
      const int x_lo = int(i0 + lo), x_hi = int(i0 + hi);
      uint32_t* row = r.words + j * r.words_per_row;
      for (int w = x_lo >> 5; w <= x_hi >> 5; ++w) {
        const int b0 = std::max(x_lo - 32 * w, 0), b1 = std::min(x_hi - 32 * w, 31);
        row[w] |= (0xFFFFFFFFu >> (31 - (b1 - b0))) << b0;
      }
    }
    e0.row += e0.step_y;
    e1.row += e1.step_y;
    e2.row += e2.step_y;
  }
}

// compute_mask_stats of a bit mask against a packed target (no ignore region), by popcounts.
MaskStats bit_mask_stats(std::span<const uint32_t> mask, std::span<const uint32_t> target, int width, int height,
                         int words_per_row) {
  MaskStats s;
  uint64_t sum_x = 0, sum_y = 0;
  int min_x = width, min_y = height, max_x = -1, max_y = -1;
  for (int y = 0; y < height; ++y)
    for (int w = 0; w < words_per_row; ++w) {
      const size_t k = size_t(y) * words_per_row + w;
      const uint32_t m = mask[k], t = target.empty() ? 0u : target[k];
      const int n = std::popcount(m);
      s.area += n;
      s.target_area += std::popcount(t);
      s.intersection += std::popcount(m & t);
      s.union_area += std::popcount(m | t);
      if (!m) continue;
      // A set bit's column is 32 w plus its index, whose binary digits the masks count.
      sum_x += uint64_t(32 * w) * n + std::popcount(m & 0xAAAAAAAAu) + 2 * std::popcount(m & 0xCCCCCCCCu) +
               4 * std::popcount(m & 0xF0F0F0F0u) + 8 * std::popcount(m & 0xFF00FF00u) +
               16 * std::popcount(m & 0xFFFF0000u);
      sum_y += uint64_t(y) * n;
      min_x = std::min(min_x, 32 * w + std::countr_zero(m));
      max_x = std::max(max_x, 32 * w + 31 - std::countl_zero(m));
      min_y = std::min(min_y, y);
      max_y = std::max(max_y, y);
    }
  set_centroid_and_box(s, sum_x, sum_y, min_x, min_y, max_x, max_y);
  return s;
}

// Point where segment inside -> outside crosses a plane. Always interpolating from the kept
// vertex makes an edge shared by two triangles clip to the bit-identical point in both, so the
// mesh stays watertight after clipping.
glm::dvec3 crossing(const glm::dvec3& inside, const glm::dvec3& outside, double f_in,
                    double f_out) {
  return inside + (outside - inside) * (f_in / (f_in - f_out));
}

// Sutherland-Hodgman in camera space against the planes in `planes`, then a fan of the convex
// result. Fan triangles share snapped vertices, so the fill rule draws their diagonals once.
template <class Fill>
void draw_clipped(const std::array<glm::dvec3, 3>& triangle, uint8_t planes, const Camera& c, const Fill& fill) {
  std::array<glm::dvec3, kMaxPolygon> buffers[2];
  std::copy(triangle.begin(), triangle.end(), buffers[0].begin());
  int n = 3, current = 0;
  for (int k = 0; k < kPlaneCount && n >= 3; ++k) {
    if (!(planes & (1 << k))) continue;
    const auto& in = buffers[current];
    auto& out = buffers[1 - current];
    int m = 0;
    for (int v = 0; v < n; ++v) {
      const glm::dvec3& p = in[v];
      const glm::dvec3& q = in[(v + 1) % n];
      const double fp = plane_value(k, c, p), fq = plane_value(k, c, q);
      if (fp >= 0) out[m++] = p;
      if ((fp >= 0) != (fq >= 0))
        out[m++] = fp >= 0 ? crossing(p, q, fp, fq) : crossing(q, p, fq, fp);
    }
    n = m;
    current = 1 - current;
  }
  if (n < 3) return;
  std::array<ScreenVertex, kMaxPolygon> screen;
  for (int v = 0; v < n; ++v) screen[v] = to_screen(c, buffers[current][v]);
  for (int v = 1; v + 1 < n; ++v) fill(screen[0], screen[v], screen[v + 1]);
}

bool is_finite(const Hypothesis& h) {
  bool finite = std::isfinite(h.K.fx) && std::isfinite(h.K.fy) && std::isfinite(h.K.cx) &&
                std::isfinite(h.K.cy);
  for (int c = 0; c < 3; ++c) {
    finite = finite && std::isfinite(h.pose.t[c]);
    for (int row = 0; row < 3; ++row) finite = finite && std::isfinite(h.pose.R[c][row]);
  }
  return finite;
}

// One hypothesis: every vertex transformed, classified and (where unclipped) projected once;
// then each triangle is rejected, filled directly, or clipped first. fill(a, b, c) draws one
// snapped triangle: into bytes and depth (fill_triangle) or into a bit mask (fill_spans).
template <class Fill>
void rasterize_one(const Mesh& mesh, const Hypothesis& h, double near, Scratch& s, const Fill& fill) {
  if (!is_finite(h)) return;  // nothing sensible to draw; the images stay empty
  const Camera c{h.K.fx, h.K.fy, h.K.cx, h.K.cy, near};
  for (size_t v = 0; v < mesh.positions.size(); ++v) {
    const glm::dvec3 p = h.pose.R * glm::dvec3(mesh.positions[v]) + h.pose.t;
    s.camera[v] = p;
    s.outcode[v] = outcode(c, p);
    if (s.outcode[v] == 0) s.screen[v] = to_screen(c, p);
  }
  const uint32_t* idx = mesh.indices.data();
  for (size_t t = 0; t < mesh.triangle_count(); ++t, idx += 3) {
    const uint8_t o0 = s.outcode[idx[0]], o1 = s.outcode[idx[1]], o2 = s.outcode[idx[2]];
    if ((o0 | o1 | o2) == 0) {
      fill(s.screen[idx[0]], s.screen[idx[1]], s.screen[idx[2]]);
    } else if ((o0 & o1 & o2) == 0 && !((o0 | o1 | o2) & kInvalid)) {
      draw_clipped({s.camera[idx[0]], s.camera[idx[1]], s.camera[idx[2]]}, o0 | o1 | o2, c, fill);
    }  // else wholly beyond one plane (e.g. behind the near plane), or not finite
  }
}

// d = near / Z back to camera Z; 0 stays 0 (empty).
void depth_to_camera_z(float* depth, size_t n, double near) {
  for (size_t k = 0; k < n; ++k)
    if (depth[k] > 0) depth[k] = float(near / double(depth[k]));
}

void validate(const Mesh& mesh) {
  if (mesh.indices.size() % 3 != 0)
    throw std::invalid_argument("cpu_rasterize: mesh '" + mesh.name +
                                "' index count is not a multiple of 3");
  for (uint32_t i : mesh.indices)
    if (i >= mesh.positions.size())
      throw std::invalid_argument("cpu_rasterize: mesh '" + mesh.name +
                                  "' has a vertex index out of range");
}

void validate(std::span<const Mesh> meshes, std::span<const Hypothesis> hypotheses, int width,
              int height, const CpuRasterOptions& options) {
  if (width <= 0 || height <= 0 || width > kMaxRasterSide || height > kMaxRasterSide)
    throw std::invalid_argument("cpu_rasterize: raster size must be in [1, 65536]");
  if (!(options.near_mm > 0) || !std::isfinite(options.near_mm))
    throw std::invalid_argument("cpu_rasterize: near plane must be positive and finite");
  if (meshes.empty()) throw std::invalid_argument("cpu_rasterize: no meshes");
  for (const Mesh& mesh : meshes) validate(mesh);
  for (size_t i = 0; i < hypotheses.size(); ++i)
    if (hypotheses[i].mesh < 0 || size_t(hypotheses[i].mesh) >= meshes.size())
      throw std::invalid_argument("cpu_rasterize: hypothesis " + std::to_string(i) + " names mesh " +
                                  std::to_string(hypotheses[i].mesh) + " of " +
                                  std::to_string(meshes.size()));
}

}  // namespace

CpuRasterOutput cpu_rasterize(const Mesh& mesh, std::span<const Hypothesis> hypotheses, int width,
                              int height, const CpuRasterOptions& options) {
  return cpu_rasterize(std::span<const Mesh>(&mesh, 1), hypotheses, width, height, options);
}

CpuRasterOutput cpu_rasterize(std::span<const Mesh> meshes, std::span<const Hypothesis> hypotheses,
                              int width, int height, const CpuRasterOptions& options) {
  validate(meshes, hypotheses, width, height, options);
  CpuRasterOutput out;
  out.width = width;
  out.height = height;
  out.count = int(hypotheses.size());
  const size_t pixels = size_t(width) * size_t(height);
  out.mask.assign(pixels * hypotheses.size(), 0);
  if (options.depth) out.depth.assign(pixels * hypotheses.size(), 0.0f);

  const double near = options.near_mm;
  const int threads = worker_threads(options.threads);
  std::vector<Scratch> scratch = worker_scratch(meshes, threads);
  parallel_for(hypotheses.size(), threads, 1, [&](int worker, size_t i) {
    const Raster r{width, height, out.mask.data() + i * pixels,
                   options.depth ? out.depth.data() + i * pixels : nullptr};
    const Mesh& mesh = meshes[size_t(hypotheses[i].mesh)];
    if (options.depth) {
      rasterize_one(mesh, hypotheses[i], near, scratch[size_t(worker)],
                    [&](const ScreenVertex& a, const ScreenVertex& b, const ScreenVertex& c) {
                      fill_triangle<true>(a, b, c, r);
                    });
      depth_to_camera_z(r.depth, pixels, near);
    } else {
      rasterize_one(mesh, hypotheses[i], near, scratch[size_t(worker)],
                    [&](const ScreenVertex& a, const ScreenVertex& b, const ScreenVertex& c) {
                      fill_triangle<false>(a, b, c, r);
                    });
    }
  });
  return out;
}

std::vector<MaskStats> cpu_silhouette_stats(std::span<const Mesh> meshes, std::span<const Hypothesis> hypotheses,
                                            std::span<const uint8_t> targets, int width, int height,
                                            const CpuRasterOptions& options) {
  validate(meshes, hypotheses, width, height, options);
  const size_t pixels = size_t(width) * size_t(height);
  if (targets.size() % pixels != 0)
    throw std::invalid_argument("cpu_silhouette_stats: the targets are not a whole number of width x height masks");
  const int words_per_row = (width + 31) / 32;
  const size_t words = size_t(words_per_row) * height, target_count = targets.size() / pixels;
  const std::vector<uint32_t> target_bits = pack_mask_bits(targets, width, height, int(target_count));
  for (size_t i = 0; i < hypotheses.size(); ++i)
    if (hypotheses[i].target >= int(target_count))
      throw std::invalid_argument("cpu_silhouette_stats: hypothesis " + std::to_string(i) + " names target " +
                                  std::to_string(hypotheses[i].target) + " of " + std::to_string(target_count));
  const int threads = worker_threads(options.threads);
  std::vector<Scratch> scratch = worker_scratch(meshes, threads);
  std::vector<std::vector<uint32_t>> bits(threads, std::vector<uint32_t>(words));
  std::vector<MaskStats> out(hypotheses.size());
  parallel_for(hypotheses.size(), threads, 1, [&](int worker, size_t i) {
    std::vector<uint32_t>& mask = bits[size_t(worker)];
    std::fill(mask.begin(), mask.end(), 0u);
    const BitRaster r{width, height, words_per_row, mask.data()};
    rasterize_one(meshes[size_t(hypotheses[i].mesh)], hypotheses[i], options.near_mm, scratch[size_t(worker)],
                  [&](const ScreenVertex& a, const ScreenVertex& b, const ScreenVertex& c) { fill_spans(a, b, c, r); });
    const int t = hypotheses[i].target;
    out[i] = bit_mask_stats(mask, t >= 0 ? std::span<const uint32_t>(target_bits).subspan(size_t(t) * words, words)
                                         : std::span<const uint32_t>(), width, height, words_per_row);
  });
  return out;
}

}  // namespace posefree
