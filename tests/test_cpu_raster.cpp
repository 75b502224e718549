// The CPU reference rasteriser against hand-worked pixel sets and analytic depth. Meshes are
// built in code so that every expected pixel can be derived on paper.
#include "engine/cpu_raster.h"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <utility>
#include <vector>

namespace posefree {
namespace {

using PixelSet = std::set<std::pair<int, int>>;  // (column i, row j)

Mesh make_mesh(std::vector<glm::vec3> positions, std::vector<uint32_t> indices) {
  Mesh mesh;
  mesh.name = "synthetic";
  mesh.positions = std::move(positions);
  mesh.indices = std::move(indices);
  return mesh;
}

// Quad a-b-c-d as triangles (a, b, c) and (a, c, d).
Mesh quad(glm::vec3 a, glm::vec3 b, glm::vec3 c, glm::vec3 d) {
  return make_mesh({a, b, c, d}, {0, 1, 2, 0, 2, 3});
}

Hypothesis hypothesis(const glm::dmat3& R, const glm::dvec3& t, const Intrinsics& K) {
  Hypothesis h;
  h.pose.R = R;
  h.pose.t = t;
  h.K = K;
  return h;
}

CpuRasterOutput render(const Mesh& mesh, const Hypothesis& h, int w, int hgt,
                       const CpuRasterOptions& options = {}) {
  return cpu_rasterize(mesh, std::span<const Hypothesis>(&h, 1), w, hgt, options);
}

PixelSet covered(std::span<const uint8_t> mask, int w) {
  PixelSet s;
  for (size_t k = 0; k < mask.size(); ++k) {
    EXPECT_TRUE(mask[k] == 0 || mask[k] == 255);
    if (mask[k]) s.insert({int(k % w), int(k / w)});
  }
  return s;
}

PixelSet rect_pixels(int i0, int i1, int j0, int j1) {  // inclusive
  PixelSet s;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) s.insert({i, j});
  return s;
}

// "Edge camera": fx = fy = 100, c = 0 and the object 100 mm in front, so a vertex at object
// (X, Y) lands exactly on x_edge = X + 0.5, y_edge = Y + 0.5 (every step exact in floating point).
const Intrinsics kEdgeK{100, 100, 0, 0};
const Hypothesis kEdgeHyp = hypothesis(glm::dmat3(1.0), {0, 0, 100}, kEdgeK);

glm::vec3 at_edge(double x_edge, double y_edge) {
  return {float(x_edge - 0.5), float(y_edge - 0.5), 0.0f};
}

// How many times each pixel is drawn when every triangle of `mesh` is rendered on its own.
std::vector<int> coverage_counts(const Mesh& mesh, const Hypothesis& h, int w, int hgt,
                                 float near_mm = kDefaultNearMm) {
  std::vector<int> counts(size_t(w) * hgt, 0);
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    const Mesh one = make_mesh(
        mesh.positions, {mesh.indices[3 * t], mesh.indices[3 * t + 1], mesh.indices[3 * t + 2]});
    const CpuRasterOutput out =
        render(one, h, w, hgt, {.near_mm = near_mm, .depth = false, .threads = 1});
    for (size_t k = 0; k < counts.size(); ++k) counts[k] += out.mask[k] != 0;
  }
  return counts;
}

PixelSet pixels_of_counts(const std::vector<int>& counts, int w) {
  PixelSet s;
  for (size_t k = 0; k < counts.size(); ++k)
    if (counts[k]) s.insert({int(k % w), int(k / w)});
  return s;
}

int max_count(const std::vector<int>& counts) {
  return *std::max_element(counts.begin(), counts.end());
}

// A square whose edges lie exactly on pixel centres: x_edge, y_edge in [2.5, 5.5]. Samples on
// the left (x = 2.5) and top (y = 2.5) edges are in, those on the right (x = 5.5) and bottom
// (y = 5.5) edges are out: columns 2..4, rows 2..4.
TEST(CpuRaster, TopLeftRuleOnSquareWithEdgesThroughPixelCentres) {
  for (bool flip : {false, true}) {
    const Mesh mesh =
        flip ? quad(at_edge(2.5, 2.5), at_edge(2.5, 5.5), at_edge(5.5, 5.5), at_edge(5.5, 2.5))
             : quad(at_edge(2.5, 2.5), at_edge(5.5, 2.5), at_edge(5.5, 5.5), at_edge(2.5, 5.5));
    const CpuRasterOutput out = render(mesh, kEdgeHyp, 10, 10);
    EXPECT_EQ(covered(out.mask_of(0), 10), rect_pixels(2, 4, 2, 4)) << "flip " << flip;
  }
}

// The same square split along its diagonal (2.5, 2.5)-(5.5, 5.5), which passes through the
// samples of (2,2), (3,3), (4,4). For the upper-right triangle that diagonal is a left edge
// (the triangle lies to its right), for the lower-left one a right edge: the diagonal pixels go
// to the upper-right triangle, and each pixel is drawn exactly once.
TEST(CpuRaster, SharedDiagonalThroughPixelCentresIsDrawnOnce) {
  const std::vector<glm::vec3> corners = {at_edge(2.5, 2.5), at_edge(5.5, 2.5), at_edge(5.5, 5.5),
                                          at_edge(2.5, 5.5)};
  const Mesh upper_right = make_mesh(corners, {0, 1, 2});
  const Mesh lower_left = make_mesh(corners, {0, 2, 3});
  EXPECT_EQ(covered(render(upper_right, kEdgeHyp, 10, 10).mask_of(0), 10),
            (PixelSet{{2, 2}, {3, 2}, {4, 2}, {3, 3}, {4, 3}, {4, 4}}));
  EXPECT_EQ(covered(render(lower_left, kEdgeHyp, 10, 10).mask_of(0), 10),
            (PixelSet{{2, 3}, {2, 4}, {3, 4}}));

  const std::vector<int> counts =
      coverage_counts(make_mesh(corners, {0, 1, 2, 0, 2, 3}), kEdgeHyp, 10, 10);
  EXPECT_EQ(max_count(counts), 1);
  EXPECT_EQ(pixels_of_counts(counts, 10), rect_pixels(2, 4, 2, 4));
}

// Square [2.5, 6.5]^2 cut at y = 4.5 (through the samples of row 4) into two rectangles, each cut
// along a diagonal that also passes through samples ((4.5, 3.5) and (4.5, 5.5)). Row 4 lies on
// the top edge of the lower rectangle, so it belongs to it alone.
TEST(CpuRaster, SharedHorizontalEdgeThroughPixelCentresIsDrawnOnce) {
  const std::vector<glm::vec3> p = {at_edge(2.5, 2.5), at_edge(6.5, 2.5), at_edge(6.5, 4.5),
                                    at_edge(2.5, 4.5), at_edge(6.5, 6.5), at_edge(2.5, 6.5)};
  const Mesh top = make_mesh(p, {0, 1, 2, 0, 2, 3});
  const Mesh bottom = make_mesh(p, {3, 2, 4, 3, 4, 5});
  EXPECT_EQ(covered(render(top, kEdgeHyp, 10, 10).mask_of(0), 10), rect_pixels(2, 5, 2, 3));
  EXPECT_EQ(covered(render(bottom, kEdgeHyp, 10, 10).mask_of(0), 10), rect_pixels(2, 5, 4, 5));

  const std::vector<int> counts =
      coverage_counts(make_mesh(p, {0, 1, 2, 0, 2, 3, 3, 2, 4, 3, 4, 5}), kEdgeHyp, 10, 10);
  EXPECT_EQ(max_count(counts), 1);
  EXPECT_EQ(pixels_of_counts(counts, 10), rect_pixels(2, 5, 2, 5));
}

// Fixed-point point (1/256 pixel) for the polygon property test.
struct FixedPoint {
  int64_t x, y;
  bool operator<(const FixedPoint& o) const { return x != o.x ? x < o.x : y < o.y; }
  bool operator==(const FixedPoint&) const = default;
};

int64_t cross(const FixedPoint& o, const FixedPoint& a, const FixedPoint& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// Monotone chain; the result has cross > 0 at every corner (interior on the E > 0 side).
std::vector<FixedPoint> convex_hull(std::vector<FixedPoint> pts) {
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  if (pts.size() < 3) return {};
  std::vector<FixedPoint> hull(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, lower = k + 1; i-- > 0;) {
    while (k >= lower && cross(hull[k - 2], hull[k - 1], pts[i]) <= 0) --k;
    hull[k++] = pts[i];
  }
  hull.resize(k - 1);
  return hull;
}

// The fill rule applied to a whole convex polygon: the sample is strictly inside, or on an edge
// that is top (dy == 0, dx > 0) or left (dy < 0) for this orientation. Any triangulation must
// reproduce exactly this set, since the rule amounts to nudging the sample by (+eps, +eps^2).
bool polygon_covers(const std::vector<FixedPoint>& poly, int64_t px, int64_t py) {
  for (size_t k = 0; k < poly.size(); ++k) {
    const FixedPoint& a = poly[k];
    const FixedPoint& b = poly[(k + 1) % poly.size()];
    const int64_t dx = b.x - a.x, dy = b.y - a.y;
    const int64_t e = dx * (py - a.y) - dy * (px - a.x);
    if (e < 0 || (e == 0 && !(dy < 0 || (dy == 0 && dx > 0)))) return false;
  }
  return true;
}

// Random convex polygons on a quarter-pixel grid (so many samples fall exactly on edges and
// vertices), triangulated as a fan from a vertex and as a fan from an interior point, each
// triangle in random winding: every pixel is drawn at most once, the union is the polygon's set,
// and drawing the whole mesh at once gives the same mask.
TEST(CpuRaster, RandomConvexPolygonsAreWatertightUnderAnyTriangulation) {
  constexpr int W = 12, H = 12;
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> quarter(-4, 4 * W + 4);
  std::bernoulli_distribution flip(0.5);
  int tested = 0;
  for (int trial = 0; trial < 150; ++trial) {
    std::vector<FixedPoint> pts;
    for (int k = 0; k < 7; ++k)
      pts.push_back({int64_t(quarter(rng)) * 64, int64_t(quarter(rng)) * 64});
    const std::vector<FixedPoint> hull = convex_hull(pts);
    if (hull.size() < 3) continue;

    PixelSet expected;
    for (int j = 0; j < H; ++j)
      for (int i = 0; i < W; ++i)
        if (polygon_covers(hull, 256 * i + 128, 256 * j + 128)) expected.insert({i, j});

    std::vector<glm::vec3> positions;
    for (const FixedPoint& p : hull) positions.push_back(at_edge(p.x / 256.0, p.y / 256.0));
    const uint32_t n = uint32_t(hull.size());
    auto add = [&](std::vector<uint32_t>& idx, uint32_t a, uint32_t b, uint32_t c) {
      if (flip(rng)) std::swap(b, c);
      idx.insert(idx.end(), {a, b, c});
    };
    std::vector<std::vector<uint32_t>> triangulations(1);
    for (uint32_t v = 1; v + 1 < n; ++v) add(triangulations[0], 0, v, v + 1);
    // Interior fan point: the vertex mean rounded to the quarter grid, if strictly inside.
    FixedPoint centre{0, 0};
    for (const FixedPoint& p : hull) centre = {centre.x + p.x, centre.y + p.y};
    centre = {(centre.x / int64_t(n) / 64) * 64, (centre.y / int64_t(n) / 64) * 64};
    bool strictly_inside = true;
    for (size_t k = 0; k < n; ++k)
      strictly_inside = strictly_inside && cross(hull[k], hull[(k + 1) % n], centre) > 0;
    if (strictly_inside) {
      positions.push_back(at_edge(centre.x / 256.0, centre.y / 256.0));
      triangulations.emplace_back();
      for (uint32_t v = 0; v < n; ++v) add(triangulations.back(), n, v, (v + 1) % n);
    }

    for (const std::vector<uint32_t>& idx : triangulations) {
      const Mesh mesh = make_mesh(positions, idx);
      const std::vector<int> counts = coverage_counts(mesh, kEdgeHyp, W, H);
      ASSERT_LE(max_count(counts), 1) << "trial " << trial;
      ASSERT_EQ(pixels_of_counts(counts, W), expected) << "trial " << trial;
      ASSERT_EQ(covered(render(mesh, kEdgeHyp, W, H).mask_of(0), W), expected) << "trial " << trial;
      ++tested;
    }
  }
  EXPECT_GT(tested, 150);
}

// A 40 mm square facing the camera at Z = 500 with f = 500 and the principal point at the raster
// centre: x_edge = X + 64, so it spans [44, 84] in both axes: pixels 44..83.
TEST(CpuRaster, FrontoParallelSquareHasExactPixelsAndDepth) {
  const Intrinsics K{500, 500, 63.5, 63.5};
  for (bool flip : {false, true}) {
    const Mesh mesh = flip ? quad({-20, -20, 0}, {-20, 20, 0}, {20, 20, 0}, {20, -20, 0})
                           : quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0});
    const CpuRasterOutput out = render(mesh, hypothesis(glm::dmat3(1.0), {0, 0, 500}, K), 128, 128);
    ASSERT_EQ(out.count, 1);
    ASSERT_EQ(out.depth.size(), size_t(128 * 128));
    EXPECT_EQ(covered(out.mask_of(0), 128), rect_pixels(44, 83, 44, 83));
    for (size_t k = 0; k < out.depth.size(); ++k) {
      if (out.mask[k]) {
        EXPECT_NEAR(out.depth[k], 500.0f, 1e-3);
      } else {
        EXPECT_EQ(out.depth[k], 0.0f);
      }
    }
  }
}

glm::dmat3 rotation(double angle_x, double angle_y, double angle_z) {
  const glm::dmat4 m =
      glm::rotate(glm::rotate(glm::rotate(glm::dmat4(1.0), angle_z, {0, 0, 1}), angle_y, {0, 1, 0}),
                  angle_x, {1, 0, 0});
  return glm::dmat3(m);
}

// A tilted 60 mm square: depth at each pixel centre matches the ray-plane intersection, and
// pixels whose ray hits clearly inside (outside) the square are (are not) drawn.
TEST(CpuRaster, TiltedPlaneDepthMatchesRayPlaneIntersection) {
  const Intrinsics K{300, 300, 63.5, 63.5};
  const glm::dmat3 R = rotation(0.35, 0.6, 0.2);
  const glm::dvec3 t{5, -3, 400};
  const double half = 30;
  const Mesh mesh = quad({-half, -half, 0}, {half, -half, 0}, {half, half, 0}, {-half, half, 0});
  const CpuRasterOutput out = render(mesh, hypothesis(R, t, K), 128, 128);
  const glm::dvec3 normal = R * glm::dvec3(0, 0, 1);
  int inside = 0;
  for (int j = 0; j < 128; ++j) {
    for (int i = 0; i < 128; ++i) {
      const glm::dvec3 ray{(i - K.cx) / K.fx, (j - K.cy) / K.fy, 1.0};
      const double Z = glm::dot(normal, t) / glm::dot(normal, ray);  // camera Z of the hit
      const glm::dvec3 local = glm::transpose(R) * (ray * Z - t);    // hit in object frame
      const double margin = std::max(std::abs(local.x), std::abs(local.y)) - half;
      const size_t k = size_t(j) * 128 + i;
      if (margin < -0.1) {
        ASSERT_EQ(out.mask[k], 255) << i << "," << j;
        ++inside;
      } else if (margin > 0.1) {
        ASSERT_EQ(out.mask[k], 0) << i << "," << j;
      }
      if (out.mask[k]) {
        EXPECT_NEAR(out.depth[k], Z, 0.01) << i << "," << j;
      }
    }
  }
  EXPECT_GT(inside, 1000);
}

TEST(CpuRaster, ObjectBehindCameraIsEmpty) {
  const Mesh mesh = quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0});
  const CpuRasterOutput out =
      render(mesh, hypothesis(glm::dmat3(1.0), {0, 0, -500}, {500, 500, 63.5, 63.5}), 128, 128);
  EXPECT_TRUE(covered(out.mask_of(0), 128).empty());
  EXPECT_TRUE(std::all_of(out.depth.begin(), out.depth.end(), [](float d) { return d == 0; }));
}

TEST(CpuRaster, WhollyOffScreenIsEmpty) {
  const Mesh mesh = quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0});
  for (glm::dvec3 t : {glm::dvec3{1000, 0, 500}, glm::dvec3{-1000, 0, 500},
                       glm::dvec3{0, 1000, 500}, glm::dvec3{0, -85, 500}}) {
    const CpuRasterOutput out =
        render(mesh, hypothesis(glm::dmat3(1.0), t, {500, 500, 63.5, 63.5}), 128, 128);
    EXPECT_TRUE(covered(out.mask_of(0), 128).empty()) << t.x << "," << t.y;
  }
}

// Shifted left by 54 mm: x_edge = X + 10 spans [-10, 30], so only columns 0..29 remain.
TEST(CpuRaster, PartlyOffScreenKeepsOnlyVisiblePixels) {
  const Mesh mesh = quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0});
  const CpuRasterOutput out =
      render(mesh, hypothesis(glm::dmat3(1.0), {-54, 0, 500}, {500, 500, 63.5, 63.5}), 128, 128);
  EXPECT_EQ(covered(out.mask_of(0), 128), rect_pixels(0, 29, 44, 83));
  // And past the bottom-right corner.
  const CpuRasterOutput corner =
      render(mesh, hypothesis(glm::dmat3(1.0), {54, 54, 500}, {500, 500, 63.5, 63.5}), 128, 128);
  EXPECT_EQ(covered(corner.mask_of(0), 128), rect_pixels(98, 127, 98, 127));
}

// A floor Y = 21 mm from Z = z_start to Z = 100, |X| <= 50, camera at the origin, f = 20, near 10.
// The ray through pixel (i, j) meets the floor at Z = f * 21 / (j - cy): the near plane cuts at
// j = cy + 42 = 105.5 and the far edge is at j = 67.7. Pixels whose hit lies in front of the near
// plane (rows >= 106) must stay empty, the others follow the analytic quad. z_start = -50 puts two
// vertices behind the camera, where projecting without clipping would fold the quad over.
TEST(CpuRaster, NearPlaneClipsExactlyAtNear) {
  const Intrinsics K{20, 20, 63.5, 63.5};
  const CpuRasterOptions options{.near_mm = 10};
  for (float z_start : {5.0f, -50.0f}) {
    const Mesh mesh = quad({-50, 21, z_start}, {50, 21, z_start}, {50, 21, 100}, {-50, 21, 100});
    const CpuRasterOutput out =
        render(mesh, hypothesis(glm::dmat3(1.0), {0, 0, 0}, K), 128, 128, options);
    int drawn = 0, clipped_away = 0, ambiguous = 0;
    for (int j = 0; j < 128; ++j) {
      for (int i = 0; i < 128; ++i) {
        const size_t k = size_t(j) * 128 + i;
        const double dv = j - K.cy;
        bool expect = false;
        if (dv > 0) {
          const double Z = K.fy * 21 / dv;
          // |X| <= 50  <=>  |u - cx| <= 50 fx / Z; distance to that boundary in pixels
          const double x_margin = 50 * K.fx / Z - std::abs(i - K.cx);
          if (std::abs(x_margin) < 0.01) {
            ++ambiguous;
            continue;
          }
          const bool on_quad = Z <= 100 && x_margin > 0;
          expect = on_quad && Z >= 10;
          clipped_away += on_quad && Z < 10;
        }
        ASSERT_EQ(out.mask[k] != 0, expect) << "z_start " << z_start << " pixel " << i << "," << j;
        if (expect) {
          ++drawn;
          // The floor is steep in screen space (|dZ/dv| = 420 / dv^2 mm per pixel), so vertex
          // snapping (up to 1/512 px) alone moves depth by more than 0.01 mm near the far edge.
          EXPECT_NEAR(out.depth[k], K.fy * 21 / dv, 0.001 + 420 / (dv * dv) / 256);
        }
      }
    }
    EXPECT_GT(drawn, 1000);
    EXPECT_GT(clipped_away, 1000);
    EXPECT_LT(ambiguous, 10);
    // The diagonal shared by the two clipped triangles is still drawn exactly once.
    const std::vector<int> counts =
        coverage_counts(mesh, hypothesis(glm::dmat3(1.0), {0, 0, 0}, K), 128, 128, options.near_mm);
    EXPECT_EQ(max_count(counts), 1);
    EXPECT_EQ(pixels_of_counts(counts, 128), covered(out.mask_of(0), 128));
  }
}

// A triangle reaching 10^7 pixels off-screen (beyond the guard band, so it is clipped in camera
// space before snapping): its long edge y_edge = x_edge + 0.3 still cuts the raster exactly where
// it should, i.e. pixel (i, j) is covered iff j > i.
TEST(CpuRaster, HugeTriangleIsClippedToTheGuardBandWithoutLosingAccuracy) {
  const double big = 1e7;
  const Mesh mesh = make_mesh({{-big, -big, 0}, {big, big, 0}, {-big, big, 0}}, {0, 1, 2});
  // x_edge = X + t.x + 64, y_edge = Y + t.y + 64
  const CpuRasterOutput out = render(
      mesh, hypothesis(glm::dmat3(1.0), {-64, -63.7, 500}, {500, 500, 63.5, 63.5}), 128, 128);
  PixelSet expected;
  for (int j = 0; j < 128; ++j)
    for (int i = 0; i < j; ++i) expected.insert({i, j});
  EXPECT_EQ(covered(out.mask_of(0), 128), expected);
  for (size_t k = 0; k < out.depth.size(); ++k) {
    if (out.mask[k]) {
      ASSERT_NEAR(out.depth[k], 500.0f, 1e-3);
    }
  }
}

TEST(CpuRaster, DegenerateTrianglesDrawNothing) {
  // 0-3: points on the line y_edge = x_edge through pixel centres; 4: a point nudged 1/1024 px off
  // that line (collinear once snapped to 1/256); 5: NaN.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Mesh mesh =
      make_mesh({at_edge(2.5, 2.5),
                 at_edge(5.5, 5.5),
                 at_edge(8.5, 8.5),
                 at_edge(3.5, 3.5),
                 at_edge(4.0 + 1.0 / 1024, 4.0),
                 {nan, 0, 0}},
                {0, 0, 0, 0, 0, 1, 0, 1, 1, 0, 1, 2, 2, 3, 0, 0, 2, 4, 0, 1, 5, 5, 5, 5});
  const CpuRasterOutput out = render(mesh, kEdgeHyp, 12, 12);
  EXPECT_TRUE(covered(out.mask_of(0), 12).empty());

  // Edge-on: a triangle in a plane through the camera centre projects to a line.
  const Mesh edge_on = make_mesh({{0, -10, 100}, {0, 10, 150}, {0, 0, 300}}, {0, 1, 2});
  const CpuRasterOutput side =
      render(edge_on, hypothesis(glm::dmat3(1.0), {0, 0, 0}, {100, 100, 31.5, 31.5}), 64, 64);
  EXPECT_TRUE(covered(side.mask_of(0), 64).empty());

  // No triangles at all.
  const CpuRasterOutput none = render(make_mesh({{0, 0, 0}}, {}), kEdgeHyp, 12, 12);
  EXPECT_TRUE(covered(none.mask_of(0), 12).empty());
}

// Random triangles with extreme coordinates: far off-screen, behind the camera, grazing the near
// plane, enormous. Nothing may be written out of bounds (run under ASan), and whatever is drawn
// lies at or beyond the near plane with a finite depth.
TEST(CpuRaster, ExtremeTrianglesAreSafe) {
  std::mt19937 rng(2024);
  std::uniform_real_distribution<double> unit(0, 1);
  auto coordinate = [&](double scale) { return float((unit(rng) * 2 - 1) * scale); };
  const CpuRasterOptions options{.near_mm = 10};
  std::vector<glm::vec3> p;
  std::vector<uint32_t> idx;
  for (int t = 0; t < 3000; ++t) {
    for (int v = 0; v < 3; ++v) {
      const double scale = std::pow(10.0, unit(rng) * 8 - 1);  // 0.1 mm .. 10^7 mm
      const float z = unit(rng) < 0.3 ? float(10 + (unit(rng) - 0.5) * 1e-3) : coordinate(scale);
      p.push_back({coordinate(scale), coordinate(scale), z});
      idx.push_back(uint32_t(p.size() - 1));
    }
  }
  const Mesh mesh = make_mesh(p, idx);
  const CpuRasterOutput out =
      render(mesh, hypothesis(glm::dmat3(1.0), {0, 0, 0}, {60, 60, 31.5, 31.5}), 64, 64, options);
  size_t drawn = 0;
  for (size_t k = 0; k < out.mask.size(); ++k) {
    ASSERT_TRUE(out.mask[k] == 0 || out.mask[k] == 255);
    if (out.mask[k]) {
      ASSERT_TRUE(std::isfinite(out.depth[k]));
      ASSERT_GE(out.depth[k], 10.0f * (1 - 1e-5f));
      ++drawn;
    } else {
      ASSERT_EQ(out.depth[k], 0.0f);
    }
  }
  EXPECT_GT(drawn, 0u);
}

TEST(CpuRaster, NonFinitePoseGivesEmptyImage) {
  const Mesh mesh = quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0});
  glm::dmat3 R(1.0);
  R[1][1] = std::numeric_limits<double>::quiet_NaN();
  const CpuRasterOutput out =
      render(mesh, hypothesis(R, {0, 0, 500}, {500, 500, 63.5, 63.5}), 64, 64);
  EXPECT_TRUE(covered(out.mask_of(0), 64).empty());
}

// Two overlapping squares, Z = 300 and Z = 400: the nearer one wins whatever the draw order.
TEST(CpuRaster, NearestSurfaceWins) {
  const Intrinsics K{300, 300, 31.5, 31.5};
  const std::vector<glm::vec3> near_sq = {
      {-30, -30, 300}, {30, -30, 300}, {30, 30, 300}, {-30, 30, 300}};
  const std::vector<glm::vec3> far_sq = {
      {-10, -10, 400}, {80, -10, 400}, {80, 80, 400}, {-10, 80, 400}};
  for (bool near_first : {true, false}) {
    std::vector<glm::vec3> p = near_first ? near_sq : far_sq;
    const std::vector<glm::vec3>& second = near_first ? far_sq : near_sq;
    p.insert(p.end(), second.begin(), second.end());
    const Mesh mesh = make_mesh(p, {0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7});
    const CpuRasterOutput out = render(mesh, hypothesis(glm::dmat3(1.0), {0, 0, 0}, K), 64, 64);
    // x_edge = X + 32 on the near square (pixels 2..61), 0.75 X + 32 on the far one (24..63):
    // pixel (32, 32) sees both, pixel (62, 62) only the far one.
    EXPECT_NEAR(out.depth[32 * 64 + 32], 300.0f, 1e-3);
    EXPECT_NEAR(out.depth[62 * 64 + 62], 400.0f, 1e-3);
  }
}

// UV sphere centred at the origin, radius r, closed (poles shared).
Mesh uv_sphere(float r, int stacks, int slices) {
  std::vector<glm::vec3> p = {{0, 0, r}, {0, 0, -r}};
  for (int s = 1; s < stacks; ++s) {
    const double theta = std::numbers::pi * s / stacks;
    for (int k = 0; k < slices; ++k) {
      const double phi = 2 * std::numbers::pi * k / slices;
      p.push_back({float(r * std::sin(theta) * std::cos(phi)),
                   float(r * std::sin(theta) * std::sin(phi)), float(r * std::cos(theta))});
    }
  }
  auto ring = [&](int s, int k) { return uint32_t(2 + (s - 1) * slices + (k % slices)); };
  std::vector<uint32_t> idx;
  for (int k = 0; k < slices; ++k) {
    idx.insert(idx.end(), {0, ring(1, k), ring(1, k + 1)});
    idx.insert(idx.end(), {1, ring(stacks - 1, k + 1), ring(stacks - 1, k)});
    for (int s = 1; s + 1 < stacks; ++s)
      idx.insert(idx.end(), {ring(s, k), ring(s + 1, k), ring(s + 1, k + 1), ring(s, k),
                             ring(s + 1, k + 1), ring(s, k + 1)});
  }
  return make_mesh(std::move(p), std::move(idx));
}

// A closed sphere: the depth is that of the front surface (within the facets' sagitta) and the
// silhouette is a disc, whatever the rotation.
TEST(CpuRaster, SphereShowsItsFrontSurface) {
  const Mesh sphere = uv_sphere(40, 48, 96);
  const Intrinsics K{400, 400, 63.5, 63.5};
  const glm::dvec3 t{3, -2, 500};
  const CpuRasterOutput out = render(sphere, hypothesis(rotation(0.3, 1.1, -0.4), t, K), 128, 128);
  int inside = 0;
  for (int j = 0; j < 128; ++j) {
    for (int i = 0; i < 128; ++i) {
      const glm::dvec3 ray = glm::normalize(glm::dvec3{(i - K.cx) / K.fx, (j - K.cy) / K.fy, 1.0});
      // |s ray - t|^2 = r^2  =>  s = ray.t - sqrt((ray.t)^2 - |t|^2 + r^2)
      const double b = glm::dot(ray, t);
      const double disc = b * b - glm::dot(t, t) + 40.0 * 40.0;
      const size_t k = size_t(j) * 128 + i;
      if (disc > 40.0 * 3) {  // clearly inside the silhouette
        ASSERT_EQ(out.mask[k], 255);
        // Facets lie inside the sphere by up to r (1 - cos(circumradius)) ~ 0.043 mm along the
        // normal, more along a grazing ray: divide by the cosine of incidence sqrt(disc) / r.
        EXPECT_NEAR(out.depth[k], (b - std::sqrt(disc)) * ray.z, 0.05 * 40 / std::sqrt(disc));
        ++inside;
      } else if (disc < -40.0 * 3) {
        ASSERT_EQ(out.mask[k], 0);
      }
    }
  }
  EXPECT_GT(inside, 2000);
}

std::vector<Hypothesis> random_hypotheses(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(-3.2, 3.2), shift(-40, 40), depth(250, 700),
      centre(20, 44);
  std::vector<Hypothesis> hyps;
  for (int i = 0; i < n; ++i) {
    const double c = centre(rng);
    hyps.push_back(hypothesis(rotation(angle(rng), angle(rng), angle(rng)),
                              {shift(rng), shift(rng), depth(rng)}, {350, 360, c, 64 - c}));
  }
  hyps[3].pose.t.z = 30;  // one hypothesis crossing the near plane
  return hyps;
}

// A sphere pierced by a slanted plate: occlusions, both windings, and (for the hypothesis at
// Z = 30) near-plane clipping.
Mesh test_object() {
  Mesh m = uv_sphere(35, 16, 32);
  const Mesh plate = quad({-60, -60, 20}, {60, -60, 20}, {60, 60, 40}, {-60, 60, 40});
  const uint32_t base = uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), plate.positions.begin(), plate.positions.end());
  for (uint32_t i : plate.indices) m.indices.push_back(base + i);
  return m;
}

TEST(CpuRaster, BatchMatchesSingleCalls) {
  const Mesh mesh = test_object();
  const std::vector<Hypothesis> hyps = random_hypotheses(12, 99);
  const CpuRasterOutput batch = cpu_rasterize(mesh, hyps, 64, 64, {.threads = 2});
  ASSERT_EQ(batch.count, 12);
  ASSERT_EQ(batch.mask.size(), size_t(12 * 64 * 64));
  ASSERT_EQ(batch.depth.size(), size_t(12 * 64 * 64));
  size_t drawn = 0;
  for (int i = 0; i < 12; ++i) {
    const CpuRasterOutput one = render(mesh, hyps[i], 64, 64);
    const auto m = batch.mask_of(i);
    const auto d = batch.depth_of(i);
    EXPECT_TRUE(std::equal(m.begin(), m.end(), one.mask.begin())) << i;
    EXPECT_TRUE(std::equal(d.begin(), d.end(), one.depth.begin())) << i;
    drawn += std::count(m.begin(), m.end(), 255);
  }
  EXPECT_GT(drawn, 1000u);
}

// A list of meshes: each hypothesis draws its own (the larger mesh first and last, so that the
// per-thread scratch must hold the largest), exactly as a one-mesh call of that mesh would.
TEST(CpuRaster, MeshListDrawsEachHypothesisOwnMesh) {
  const std::vector<Mesh> meshes{quad({-30, -30, 0}, {30, -30, 0}, {30, 30, 0}, {-30, 30, 0}),
                                 test_object(), uv_sphere(20, 8, 16)};
  std::vector<Hypothesis> hyps = random_hypotheses(12, 5);
  for (size_t i = 0; i < hyps.size(); ++i) hyps[i].mesh = int((i * 7 + i / 4) % meshes.size());
  const CpuRasterOutput mixed = cpu_rasterize(meshes, hyps, 64, 64, {.threads = 2});
  ASSERT_EQ(mixed.count, 12);
  for (size_t i = 0; i < hyps.size(); ++i) {
    Hypothesis alone = hyps[i];
    alone.mesh = 0;
    const CpuRasterOutput one = render(meshes[size_t(hyps[i].mesh)], alone, 64, 64);
    const auto m = mixed.mask_of(int(i));
    const auto d = mixed.depth_of(int(i));
    EXPECT_TRUE(std::equal(m.begin(), m.end(), one.mask.begin())) << i;
    EXPECT_TRUE(std::equal(d.begin(), d.end(), one.depth.begin())) << i;
  }
  hyps[4].mesh = 3;
  EXPECT_THROW(cpu_rasterize(meshes, hyps, 64, 64), std::invalid_argument);
  hyps[4].mesh = -1;
  EXPECT_THROW(cpu_rasterize(meshes, hyps, 64, 64), std::invalid_argument);
  for (Hypothesis& h : hyps) h.mesh = 0;
  hyps[4].mesh = 1;  // the one-mesh call knows only mesh 0
  EXPECT_THROW(cpu_rasterize(meshes[0], hyps, 64, 64), std::invalid_argument);
  EXPECT_THROW(cpu_rasterize(std::span<const Mesh>(), {}, 64, 64), std::invalid_argument);
}

// The span rasteriser's statistics (bit masks, row spans, popcounts) against compute_mask_stats
// of the reference's masks: the same numbers, exactly, at raster widths that are and are not a
// multiple of 32, for meshes of both windings, a hypothesis crossing the near plane, and without
// a target.
TEST(CpuRaster, SilhouetteStatsFromSpansEqualTheReferenceMasksStats) {
  const std::vector<Mesh> meshes{test_object(), uv_sphere(20, 8, 16)};
  for (const auto [w, h] : {std::pair{64, 64}, std::pair{70, 45}, std::pair{33, 97}}) {
    std::vector<Hypothesis> hyps = random_hypotheses(24, unsigned(w + h));
    std::vector<Hypothesis> targets(hyps.begin(), hyps.begin() + 3);
    for (size_t i = 0; i < hyps.size(); ++i) {
      hyps[i].mesh = int(i % 2);
      hyps[i].target = i == 5 ? -1 : int(i % 3);
      hyps[i].K.cx *= w / 64.0, hyps[i].K.cy *= h / 64.0;
    }
    for (Hypothesis& t : targets) t.K = hyps[0].K;
    const CpuRasterOutput target_masks = cpu_rasterize(meshes, targets, w, h, {.depth = false});
    const CpuRasterOutput masks = cpu_rasterize(meshes, hyps, w, h, {.depth = false});
    const std::vector<MaskStats> stats = cpu_silhouette_stats(meshes, hyps, target_masks.mask, w, h, {.threads = 2});
    ASSERT_EQ(stats.size(), hyps.size());
    uint32_t drawn = 0;
    for (size_t i = 0; i < hyps.size(); ++i) {
      const int t = hyps[i].target;
      const MaskStats want = compute_mask_stats(masks.mask_of(int(i)),
                                                t >= 0 ? target_masks.mask_of(t) : std::span<const uint8_t>(), w, h);
      const MaskStats& got = stats[i];
      EXPECT_EQ(got.area, want.area) << w << "x" << h << " " << i;
      EXPECT_EQ(got.target_area, want.target_area) << i;
      EXPECT_EQ(got.intersection, want.intersection) << i;
      EXPECT_EQ(got.union_area, want.union_area) << i;
      ASSERT_EQ(got.centroid.has_value(), want.centroid.has_value()) << i;
      if (want.centroid) EXPECT_EQ(*got.centroid, *want.centroid) << i;
      ASSERT_EQ(got.bbox.has_value(), want.bbox.has_value()) << i;
      if (want.bbox) {
        EXPECT_EQ(got.bbox->x, want.bbox->x) << i;
        EXPECT_EQ(got.bbox->y, want.bbox->y) << i;
        EXPECT_EQ(got.bbox->width, want.bbox->width) << i;
        EXPECT_EQ(got.bbox->height, want.bbox->height) << i;
      }
      drawn += got.area;
    }
    EXPECT_GT(drawn, 1000u) << w << "x" << h;
  }
  std::vector<Hypothesis> hyps = random_hypotheses(4, 1);
  hyps[2].target = 1;  // one target given
  EXPECT_THROW(cpu_silhouette_stats(meshes, hyps, std::vector<uint8_t>(64 * 64), 64, 64), std::invalid_argument);
  EXPECT_THROW(cpu_silhouette_stats(meshes, hyps, std::vector<uint8_t>(100), 64, 64), std::invalid_argument);
}

TEST(CpuRaster, ThreadCountDoesNotChangeResults) {
  const Mesh mesh = test_object();
  const std::vector<Hypothesis> hyps = random_hypotheses(17, 7);
  const CpuRasterOutput one = cpu_rasterize(mesh, hyps, 48, 40, {.threads = 1});
  const CpuRasterOutput two = cpu_rasterize(mesh, hyps, 48, 40, {.threads = 2});
  const CpuRasterOutput all = cpu_rasterize(mesh, hyps, 48, 40, {.threads = 0});
  EXPECT_EQ(one.mask, two.mask);
  EXPECT_EQ(one.mask, all.mask);
  ASSERT_EQ(one.depth.size(), two.depth.size());
  EXPECT_EQ(std::memcmp(one.depth.data(), two.depth.data(), one.depth.size() * sizeof(float)), 0);
  EXPECT_EQ(std::memcmp(one.depth.data(), all.depth.data(), one.depth.size() * sizeof(float)), 0);
}

TEST(CpuRaster, MaskDoesNotDependOnDepthOption) {
  const Mesh mesh = test_object();
  const std::vector<Hypothesis> hyps = random_hypotheses(6, 3);
  const CpuRasterOutput with = cpu_rasterize(mesh, hyps, 64, 64);
  const CpuRasterOutput without = cpu_rasterize(mesh, hyps, 64, 64, {.depth = false});
  EXPECT_TRUE(without.depth.empty());
  EXPECT_EQ(with.mask, without.mask);
  for (size_t k = 0; k < with.mask.size(); ++k) ASSERT_EQ(with.mask[k] != 0, with.depth[k] > 0);
}

TEST(CpuRaster, EmptyBatchAndInvalidArguments) {
  const Mesh mesh = quad({-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0});
  const CpuRasterOutput none = cpu_rasterize(mesh, {}, 32, 16);
  EXPECT_EQ(none.count, 0);
  EXPECT_EQ(none.width, 32);
  EXPECT_EQ(none.height, 16);
  EXPECT_TRUE(none.mask.empty());

  const Hypothesis h = kEdgeHyp;
  EXPECT_THROW(render(mesh, h, 0, 16), std::invalid_argument);
  EXPECT_THROW(render(mesh, h, 16, -1), std::invalid_argument);
  EXPECT_THROW(render(mesh, h, 16, 16, {.near_mm = 0}), std::invalid_argument);
  EXPECT_THROW(render(mesh, h, 16, 16, {.near_mm = std::numeric_limits<float>::quiet_NaN()}),
               std::invalid_argument);
  EXPECT_THROW(render(make_mesh(mesh.positions, {0, 1, 4}), h, 16, 16), std::invalid_argument);
  EXPECT_THROW(render(make_mesh(mesh.positions, {0, 1}), h, 16, 16), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
