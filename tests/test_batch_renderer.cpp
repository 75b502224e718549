// GPU masks and depth against the CPU reference rasteriser, on real meshes (the LINEMOD ones where
// the LM-O sample is, else the toy figure: tests/vk_test_env.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>

#include "tests/gpu_test_util.h"
#include "tests/lmo_data.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

using testing::compare_masks;
using testing::GpuImages;
using testing::render_on_gpu;
using testing::triangle_soup;

// Every test runs with both rasterisers: each must agree with the CPU reference.
class BatchRendererTest : public testing::VulkanTest,
                          public ::testing::WithParamInterface<Rasterizer> {
 protected:
  GpuImages render(const Mesh& mesh, const std::vector<Hypothesis>& hyps, int w, int h,
                   bool color = false) {
    return render_on_gpu(ctx(), mesh, hyps, w, h, GetParam(), color);
  }
  // Renders `mesh` (vertices in mm at z about 1000) at the identity pose with f = 1000 px centred
  // on a w x h raster, checks it against the CPU reference (the compute rasteriser exactly, mask
  // and depth) and returns the pixels of the union.
  size_t soup_matches_cpu(const Mesh& mesh, int w, int h);
};

// Masks agree but for a sliver of edge pixels, and depth agrees where both are set.
void expect_matches_cpu(const Mesh& mesh, const std::vector<Hypothesis>& hyps, const GpuImages& gpu,
                        double max_mask_fraction = 0.002, double depth_tol_mm = 0.05) {
  const auto cpu = cpu_rasterize(mesh, hyps, gpu.width, gpu.height);
  const size_t pixels = size_t(gpu.width) * gpu.height;
  size_t differing = 0, union_pixels = 0, depth_checked = 0, depth_bad = 0;
  double worst_depth = 0;
  for (int i = 0; i < gpu.count; ++i) {
    const auto m = compare_masks(std::span(gpu.mask).subspan(i * pixels, pixels), cpu.mask_of(i));
    differing += m.differing;
    union_pixels += m.union_pixels;
    // Per image, no more than a thin edge differs.
    EXPECT_LE(m.differing, 8 + m.union_pixels / 100) << "hypothesis " << i;
    const auto cd = cpu.depth_of(i);
    for (size_t p = 0; p < pixels; ++p) {
      const float g = gpu.depth[i * pixels + p];
      if (g > 0 && cd[p] > 0) {
        ++depth_checked;
        const double err = std::abs(double(g) - cd[p]);
        worst_depth = std::max(worst_depth, err);
        // Where two surfaces meet, the nearest one can differ between implementations.
        depth_bad += err > depth_tol_mm;
      }
    }
  }
  const double fraction = union_pixels ? double(differing) / union_pixels : 0;
  ::testing::Test::RecordProperty("mask_differing_pixels", int(differing));
  ::testing::Test::RecordProperty("mask_union_pixels", int(union_pixels));
  std::printf("  masks: %zu of %zu union pixels differ (%.4f%%); depth: %zu of %zu pixels beyond "
              "%.2f mm (worst %.3f mm)\n",
              differing, union_pixels, 100 * fraction, depth_bad, depth_checked, depth_tol_mm,
              worst_depth);
  EXPECT_GT(union_pixels, 0u);
  EXPECT_LE(fraction, max_mask_fraction);
  EXPECT_LE(double(depth_bad), 0.001 * depth_checked + 2);
}

size_t BatchRendererTest::soup_matches_cpu(const Mesh& mesh, int w, int h) {
  Hypothesis hyp;
  hyp.pose.t = {0, 0, 0};
  hyp.K = {1000, 1000, 0.5 * w - 0.5, 0.5 * h - 0.5};
  const auto gpu = render(mesh, {hyp}, w, h);
  const bool exact = GetParam() == Rasterizer::kCompute;  // it applies the CPU's rule exactly
  const auto cpu = cpu_rasterize(mesh, std::span(&hyp, 1), w, h);
  const auto agreement = compare_masks(gpu.mask, cpu.mask_of(0));
  if (exact) {
    EXPECT_EQ(agreement.differing, 0u);
  }
  expect_matches_cpu(mesh, {hyp}, gpu, exact ? 0.0 : 0.002);
  return agreement.union_pixels;
}

TEST_P(BatchRendererTest, SingleHypothesisMatchesCpu) {
  const auto hyps = random_views(testing::object_mesh(), 1, 128, 128, 0.8, 1);
  expect_matches_cpu(testing::object_mesh(), hyps, render(testing::object_mesh(), hyps, 128, 128));
}

TEST_P(BatchRendererTest, SevenHypothesesNonSquareMatchCpu) {
  const auto hyps = random_views(testing::object_mesh(), 7, 96, 64, 0.7, 2);
  expect_matches_cpu(testing::object_mesh(), hyps, render(testing::object_mesh(), hyps, 96, 64));
}

TEST_P(BatchRendererTest, Batch256MatchesCpu) {
  const auto hyps = random_views(testing::object_mesh(), 256, 128, 128, 0.8, 3);
  expect_matches_cpu(testing::object_mesh(), hyps, render(testing::object_mesh(), hyps, 128, 128));
}

TEST_P(BatchRendererTest, Batch1024MatchesCpu) {
  const auto hyps = random_views(testing::object_mesh(), 1024, 64, 48, 0.8, 4);
  expect_matches_cpu(testing::object_mesh(), hyps, render(testing::object_mesh(), hyps, 64, 48));
}

// Real LM-O ground-truth poses in the real 640x480 camera, for every mesh of the sample.
TEST_P(BatchRendererTest, RealPosesOfEveryObjectMatchCpu) {
  POSEFREE_SKIP_WITHOUT_LMO();
  std::ifstream f(testing::lmo_dir() / "test" / "000002" / "scene_gt.json");
  ASSERT_TRUE(f) << "LM-O sample missing";
  const auto gt = nlohmann::json::parse(f);
  const Intrinsics K{572.4114, 573.57043, 325.2611, 242.04899};
  for (int obj : {1, 5, 6, 8, 9, 11}) {
    const Mesh mesh = load_mesh(testing::lmo_model(obj));
    std::vector<Hypothesis> hyps;
    for (const auto& [im, annotations] : gt.items()) {
      for (const auto& a : annotations)
        if (a["obj_id"] == obj && hyps.size() < 3)
          hyps.push_back({pose_from_bop(a["cam_R_m2c"].get<std::array<double, 9>>(),
                                        a["cam_t_m2c"].get<std::array<double, 3>>()),
                          K, -1});
    }
    ASSERT_EQ(hyps.size(), 3u) << "object " << obj;
    SCOPED_TRACE("object " + std::to_string(obj));
    expect_matches_cpu(mesh, hyps, render(mesh, hyps, 640, 480));
  }
}

// A crop rendered at the crop's intrinsics is the same picture as the window cut out of a full
// render (at the same pixel scale) and, zoomed, still matches the CPU reference.
TEST_P(BatchRendererTest, CropsRenderTheWindowDirectly) {
  const Intrinsics K{572.4114, 573.57043, 325.2611, 242.04899};
  Hypothesis full = random_views(testing::object_mesh(), 1, 640, 480, 0.2, 5)[0];
  full.K = K;
  full.pose.t = full.pose.t * (1.0 / full.pose.t.z) * 600.0;  // ape ~100 px across
  full.pose.t.x += 40;
  const Window window{300, 200, 160, 120};
  Hypothesis crop = full;
  crop.K = crop_intrinsics(K, window, 160, 120);
  const auto big = render(testing::object_mesh(), {full}, 640, 480);
  const auto small = render(testing::object_mesh(), {crop}, 160, 120);
  size_t differing = 0, inside = 0;
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 160; ++x) {
      const bool a = big.mask[size_t(y + 200) * 640 + (x + 300)] != 0;
      const bool b = small.mask[size_t(y) * 160 + x] != 0;
      differing += a != b;
      inside += a;
    }
  EXPECT_GT(inside, 500u);
  EXPECT_LE(differing, inside / 200 + 2);
  // Zoomed 2x into a smaller window: matches the CPU reference at the same intrinsics.
  Hypothesis zoom = full;
  zoom.K = crop_intrinsics(K, Window{310, 210, 120, 90}, 240, 180);
  expect_matches_cpu(testing::object_mesh(), {zoom}, render(testing::object_mesh(), {zoom}, 240, 180));
}

// Triangles far larger than the raster, cut by its edges: the coverage loop's 32-bit fast path
// must hand them to the 64-bit one rather than overflow.
TEST_P(BatchRendererTest, HugeTrianglesMatchCpu) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<float> coordinate(-300.0f, 360.0f);
  // With fx = fy = 1000, cx = cy = -0.5 and Z = 1000 mm, X and Y are the edge coordinates in px.
  const Intrinsics K{1000, 1000, -0.5, -0.5};
  std::vector<std::array<glm::vec2, 3>> triangles{
      {glm::vec2(-147.5f, 105.6f), glm::vec2(63.8f, 63.3f), glm::vec2(61.8f, -116.5f)}};
  for (int i = 0; i < 40; ++i)
    triangles.push_back({glm::vec2(coordinate(rng), coordinate(rng)),
                         glm::vec2(coordinate(rng), coordinate(rng)),
                         glm::vec2(coordinate(rng), coordinate(rng))});
  for (const auto& t : triangles) {
    Mesh mesh;
    mesh.name = "triangle";
    for (const glm::vec2& v : t) mesh.positions.push_back({v.x, v.y, 0.0f});
    mesh.normals.assign(3, {0, 0, -1});
    mesh.colors.assign(3, {1, 1, 1});
    mesh.indices = {0, 1, 2};
    Hypothesis h;
    h.pose.t = {0, 0, 1000};
    h.K = K;
    const auto gpu = render(mesh, {h}, 64, 64);
    const auto cpu = cpu_rasterize(mesh, std::span(&h, 1), 64, 64);
    EXPECT_EQ(compare_masks(gpu.mask, cpu.mask_of(0)).differing, 0u)
        << "triangle (" << t[0].x << ", " << t[0].y << "), (" << t[1].x << ", " << t[1].y
        << "), (" << t[2].x << ", " << t[2].y << ")";
  }
}

// Long thin triangles, 128 px or more across but with few samples in their box: the raster pass's
// 32-bit set-up cannot take them (triangle_setup.glsl, setup_edges32), so they go to the large
// pass, which must draw them as the CPU does, depth and nearest triangle included.
TEST_P(BatchRendererTest, LongThinTrianglesMatchCpu) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> x(-120, 120), y(-120, 120), z(900, 1100), width(0.3f, 2.5f);
  std::vector<std::array<glm::vec3, 3>> triangles;
  for (int i = 0; i < 60; ++i) {
    // Alternately horizontal and vertical, from 129 to 247 px long (f = 1000 px at 1000 mm), each
    // at one depth so that where they cross the nearest one is unambiguous.
    const float x0 = x(rng), y0 = y(rng), w = width(rng), d = z(rng), length = 129.0f + float(i) * 2.0f;
    if (i % 2 == 0)
      triangles.push_back({glm::vec3(x0 - length / 2, y0, d), glm::vec3(x0 + length / 2, y0 + w, d),
                           glm::vec3(x0 - length / 2, y0 + w, d)});
    else
      triangles.push_back({glm::vec3(x0, y0 - length / 2, d), glm::vec3(x0 + w, y0 + length / 2, d),
                           glm::vec3(x0 + w, y0 - length / 2, d)});
  }
  EXPECT_GT(soup_matches_cpu(triangle_soup(triangles), 256, 256), 3000u);
}

// llvmpipe ends a shader's loops after 65,535 iterations per SIMD vector and carries on as if
// they had finished (shaders/raster_fill.glsl). Before the compute rasteriser bounded its loops,
// a 286 x 286 px square at 640 x 480 came out 65,079 of 82,082 pixels. Large triangles, at
// 640 x 480 and 1920 x 1080, are drawn whole and exactly as the CPU reference draws them.
TEST_P(BatchRendererTest, LargeTrianglesAtFullFrameMatchCpu) {
  // With f = 1000 px at Z = 1000 mm, X and Y are pixels from the principal point.
  const auto square = [](float half, float z) {
    const glm::vec3 a(-half, -half, z), b(half, -half, z), c(half, half, z), d(-half, half, z);
    return std::vector<std::array<glm::vec3, 3>>{{a, b, c}, {a, c, d}};
  };
  // A tilted triangle larger than the frame: its depth varies over every pixel.
  const std::vector<std::array<glm::vec3, 3>> beyond{
      {glm::vec3(-3000, -2500, 900), glm::vec3(3500, -2000, 1300), glm::vec3(-1000, 3000, 1100)}};
  Hypothesis h;
  h.pose.t = {0, 0, 0};
  for (const auto& [w, hgt] : {std::pair{640, 480}, std::pair{1920, 1080}}) {
    h.K = {1000, 1000, 0.5 * w - 0.5, 0.5 * hgt - 0.5};
    for (const Mesh& mesh : {triangle_soup(square(143, 1000)), triangle_soup(beyond)}) {
      SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(hgt) + ", " +
                   std::to_string(mesh.triangle_count()) + " triangles");
      const auto gpu = render(mesh, {h}, w, hgt);
      const auto cpu = cpu_rasterize(mesh, std::span(&h, 1), w, hgt);
      const auto agreement = compare_masks(gpu.mask, cpu.mask_of(0));
      EXPECT_EQ(agreement.differing, 0u) << agreement.union_pixels << " pixels in the union";
      EXPECT_GT(agreement.union_pixels, 80000u);
      expect_matches_cpu(mesh, {h}, gpu, 0.0);
    }
  }
}

// Many triangles, each below the large-triangle size, whose fills in one subgroup add up to
// several times the loop limit (about 30 per invocation, each a 3,600-sample box), at depths
// that interleave: every one is drawn, and the nearest wins as on the CPU.
TEST_P(BatchRendererTest, ManyMediumTrianglesBeyondTheLoopBudgetMatchCpu) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> x(-320, 260), y(-240, 180), z(900, 1100);
  std::vector<std::array<glm::vec3, 3>> triangles;
  for (int i = 0; i < 64 * 30; ++i) {
    const float x0 = x(rng), y0 = y(rng);
    triangles.push_back(
        {glm::vec3(x0, y0, z(rng)), glm::vec3(x0 + 59, y0, z(rng)), glm::vec3(x0, y0 + 59, z(rng))});
  }
  soup_matches_cpu(triangle_soup(triangles), 640, 480);
}

// Large triangles across the near plane, clipped to fans whose triangles are larger than the
// frame, three hypotheses in one batch.
TEST_P(BatchRendererTest, LargeClippedTrianglesMatchCpu) {
  // A floor 300 mm below the camera, from 2 mm (inside the 10 mm near plane) to 4 m.
  const glm::vec3 a(-800, 300, 2), b(800, 300, 2), c(800, 300, 4000), d(-800, 300, 4000);
  const Mesh floor = triangle_soup({{a, b, c}, {a, c, d}});
  std::vector<Hypothesis> hyps(3);
  for (int i = 0; i < 3; ++i) {
    hyps[i].pose.t = {40.0 * i - 40, -60.0 * i, 0};
    hyps[i].K = {500, 500, 319.5, 239.5};
  }
  const auto gpu = render(floor, hyps, 640, 480);
  // The compute rasteriser interpolates depth in float from vertices projected up to ~10^5 px
  // away: up to 0.1 mm off at 4 m (25 ppm), as before large triangles had a pass of their own.
  expect_matches_cpu(floor, hyps, gpu, 0.002, 0.15);
  const auto cpu = cpu_rasterize(floor, hyps, 640, 480);
  for (int i = 0; i < 3; ++i) {
    const size_t pixels = 640 * 480;
    const auto agreement = compare_masks(std::span(gpu.mask).subspan(i * pixels, pixels), cpu.mask_of(i));
    EXPECT_GT(agreement.union_pixels, 60000u) << "hypothesis " << i;
    EXPECT_LE(agreement.differing, 2 + agreement.union_pixels / 10000) << "hypothesis " << i;
  }
}

TEST_P(BatchRendererTest, DepthIsCameraZInMillimetres) {
  // A camera-facing square at Z = 500 mm: depth exactly 500 wherever it is drawn.
  const Mesh quad = testing::camera_facing_square();
  Hypothesis h;
  h.pose.t = {0, 0, 500};
  h.K = {200, 200, 63.5, 63.5};
  const auto gpu = render(quad, {h}, 128, 128);
  // 100 mm at 500 mm with f = 200 px: 40 px wide, centred.
  size_t area = 0;
  for (size_t p = 0; p < gpu.mask.size(); ++p)
    if (gpu.mask[p]) {
      ++area;
      EXPECT_NEAR(gpu.depth[p], 500.0f, 1e-3f);
    } else {
      EXPECT_EQ(gpu.depth[p], 0.0f);
    }
  EXPECT_EQ(area, 40u * 40u);
}

TEST_P(BatchRendererTest, BehindCameraAndOffScreenDrawNothing) {
  auto hyps = random_views(testing::object_mesh(), 3, 128, 128, 0.8, 6);
  hyps[0].pose.t.z = -hyps[0].pose.t.z;  // behind the camera
  hyps[1].pose.t.x += 5000;              // far right, outside the raster
  hyps[2].pose.t.y -= 5000;              // far above
  const auto gpu = render(testing::object_mesh(), hyps, 128, 128);
  for (uint8_t m : gpu.mask) EXPECT_EQ(m, 0);
  for (float d : gpu.depth) EXPECT_EQ(d, 0.0f);
}

TEST_P(BatchRendererTest, PartlyOffScreenKeepsOnlyVisiblePixels) {
  auto hyps = random_views(testing::object_mesh(), 4, 128, 128, 0.8, 7);
  hyps[0].K.cx = 0;    // centred on the left edge
  hyps[1].K.cx = 127;  // right edge
  hyps[2].K.cy = 0;    // top edge
  hyps[3].K.cy = 127;  // bottom edge
  const auto gpu = render(testing::object_mesh(), hyps, 128, 128);
  // Neighbouring tiles of the atlas stay untouched: each image matches its own CPU render.
  expect_matches_cpu(testing::object_mesh(), hyps, gpu);
}

TEST_P(BatchRendererTest, NearPlaneCrossingMatchesCpu) {
  // The ape's centre 30 mm in front of the camera: the near plane (10 mm) cuts through it. A
  // wide lens (f = 20 px) keeps the cut visible inside the raster instead of filling it.
  auto hyps = random_views(testing::object_mesh(), 4, 128, 128, 0.8, 8);
  for (auto& h : hyps) {
    h.pose.t += glm::dvec3(0, 0, 30.0 - h.pose.t.z);
    h.K = {20, 20, 63.5, 63.5};
  }
  const auto gpu = render(testing::object_mesh(), hyps, 128, 128);
  // The same poses with a near plane behind the object's nearest point draw more.
  const auto unclipped = cpu_rasterize(testing::object_mesh(), hyps, 128, 128, {.near_mm = 1.0f});
  size_t drawn = 0, drawn_unclipped = 0;
  for (uint8_t m : gpu.mask) drawn += m != 0;
  for (uint8_t m : unclipped.mask) drawn_unclipped += m != 0;
  EXPECT_GT(drawn, 0u);
  EXPECT_LT(drawn, drawn_unclipped) << "the near plane clipped nothing";
  for (float d : gpu.depth) {
    if (d > 0) {
      EXPECT_GE(d, kDefaultNearMm * 0.999f);
    }
  }
  expect_matches_cpu(testing::object_mesh(), hyps, gpu, 0.005);
}

TEST_P(BatchRendererTest, DegenerateTrianglesChangeNothing) {
  Mesh mesh = testing::object_mesh();
  const uint32_t v = uint32_t(mesh.vertex_count());
  mesh.positions.push_back(mesh.positions[0]);
  mesh.positions.push_back(mesh.positions[0] + glm::vec3(1, 1, 1));
  mesh.positions.push_back(mesh.positions[0] + glm::vec3(2, 2, 2));  // collinear
  for (int i = 0; i < 3; ++i) {
    mesh.normals.push_back({0, 0, 1});
    mesh.colors.push_back({1, 1, 1});
  }
  mesh.indices.insert(mesh.indices.end(), {0, 0, 0, v, v, v + 1, v, v + 1, v + 2});
  const auto hyps = random_views(testing::object_mesh(), 8, 96, 96, 0.8, 9);
  const auto with = render(mesh, hyps, 96, 96);
  const auto without = render(testing::object_mesh(), hyps, 96, 96);
  EXPECT_EQ(with.mask, without.mask);
}

TEST_P(BatchRendererTest, ColourFollowsVertexColours) {
  POSEFREE_SKIP_WITHOUT_LMO();  // the colour checked is the ape's
  const auto hyps = random_views(testing::ape(), 2, 96, 96, 0.8, 10);
  const auto gpu = render(testing::ape(), hyps, 96, 96, true);
  double r = 0, g = 0, b = 0;
  size_t n = 0;
  for (size_t p = 0; p < gpu.mask.size(); ++p) {
    const uint8_t* c = &gpu.color[3 * p];
    if (gpu.mask[p]) {
      r += c[0], g += c[1], b += c[2], ++n;
    } else {
      EXPECT_EQ(c[0] + c[1] + c[2], 0) << "background must be black";
    }
  }
  ASSERT_GT(n, 0u);
  // The LINEMOD ape is brown-red: red dominates.
  EXPECT_GT(r / n, 1.3 * (b / n));
  EXPECT_GT(r / n, 40.0);
}

TEST_P(BatchRendererTest, BadInputIsRejectedWithAMessage) {
  GpuMeshTable mesh(ctx(), testing::object_mesh());
  BatchRenderer renderer(ctx(), {.width = 64, .height = 64, .max_batch = 4, .rasterizer = GetParam()});
  auto hyps = random_views(testing::object_mesh(), 5, 64, 64, 0.8, 11);
  auto record = [&](std::span<const Hypothesis> batch) {
    ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { renderer.record(cmd, mesh, batch); });
  };
  EXPECT_THROW(record(hyps), std::invalid_argument);  // 5 > max_batch 4
  EXPECT_THROW(record({}), std::invalid_argument);
  hyps[0].pose.t.x = std::nan("");
  try {
    record(std::span(hyps).first(1));
    FAIL() << "NaN pose accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("invalid pose"), std::string::npos) << e.what();
  }
  hyps[1].K.fx = 0;
  EXPECT_THROW(record(std::span(hyps).subspan(1, 1)), std::invalid_argument);
  // Too large for the device's image limit: a message naming the sizes, not a crash.
  try {
    BatchRenderer huge(ctx(), {.width = 1024, .height = 1024, .max_batch = 1024, .rasterizer = GetParam()});
    FAIL() << "oversized atlas accepted";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("1024"), std::string::npos) << e.what();
  }
  Mesh broken = testing::object_mesh();
  broken.indices.push_back(uint32_t(broken.vertex_count()) + 5);
  broken.indices.push_back(0);
  broken.indices.push_back(1);
  EXPECT_THROW(GpuMeshTable(ctx(), broken), MeshError);
}

// A mixed table: three object meshes of different vertex and triangle counts and a
// two-triangle square, so that every dispatch covers meshes smaller than its largest.
const std::vector<Mesh>& mixed_meshes() {
  static const std::vector<Mesh> meshes{testing::object_mesh(), testing::second_object_mesh(),
                                        simplify_mesh(testing::toy_figure(), 700), testing::camera_facing_square()};
  return meshes;
}

// `count` hypotheses, each a random view of a randomly drawn mesh: runs of every length, in no
// sorted order.
std::vector<Hypothesis> mixed_hypotheses(std::span<const Mesh> meshes, int count, int w, int h,
                                         uint32_t seed) {
  std::vector<std::vector<Hypothesis>> views;
  for (const Mesh& m : meshes) views.push_back(random_views(m, count, w, h, 0.8, seed + uint32_t(views.size())));
  std::mt19937 rng(seed);
  std::vector<Hypothesis> hyps;
  for (int i = 0; i < count; ++i) {
    const int m = int(rng() % meshes.size());
    hyps.push_back(views[m][i]);
    hyps.back().mesh = m;
  }
  return hyps;
}

template <typename T>
size_t differences(std::span<const T> a, std::span<const T> b) {
  size_t n = 0;
  for (size_t k = 0; k < a.size(); ++k) n += a[k] != b[k];
  return n;
}

// One submission of hypotheses of four meshes in mixed order is, pixel for pixel, what one
// submission per mesh gives (mask, depth and colour), and its masks are the CPU reference's.
// Every seventh hypothesis is cut by the near plane, so the clip pass sees the mix too.
TEST_P(BatchRendererTest, MixedTableEqualsOneSubmissionPerMesh) {
  const auto& meshes = mixed_meshes();
  const int w = 96, h = 80;
  auto hyps = mixed_hypotheses(meshes, 48, w, h, 21);
  for (size_t i = 3; i < hyps.size(); i += 7) {
    hyps[i].pose.t += glm::dvec3(0, 0, 30.0 - hyps[i].pose.t.z);
    hyps[i].K = {20, 20, 47.5, 39.5};
  }
  const GpuImages mixed = render_on_gpu(ctx(), meshes, hyps, w, h, GetParam(), true);
  const size_t pixels = size_t(w) * h;
  for (size_t m = 0; m < meshes.size(); ++m) {
    // The whole batch drawn with this mesh alone, so that every hypothesis keeps its atlas tile.
    auto alone = hyps;
    for (Hypothesis& a : alone) a.mesh = 0;
    const GpuImages single = render(meshes[m], alone, w, h, true);
    int drawn = 0;
    for (size_t i = 0; i < hyps.size(); ++i) {
      if (hyps[i].mesh != int(m)) continue;
      SCOPED_TRACE("hypothesis " + std::to_string(i) + ", mesh '" + meshes[m].name + "'");
      const auto image = [&](const auto& all, size_t channels) {
        return std::span(all).subspan(i * pixels * channels, pixels * channels);
      };
      EXPECT_EQ(differences(image(mixed.mask, 1), image(single.mask, 1)), 0u);
      EXPECT_EQ(differences(image(mixed.depth, 1), image(single.depth, 1)), 0u);
      EXPECT_EQ(differences(image(mixed.color, 3), image(single.color, 3)), 0u);
      drawn += std::count(image(mixed.mask, 1).begin(), image(mixed.mask, 1).end(), 255) > 0;
    }
    EXPECT_GT(drawn, 0) << "no visible hypothesis of mesh '" << meshes[m].name << "'";
  }
  const auto cpu = cpu_rasterize(meshes, hyps, w, h, {.depth = false});
  const auto agreement = compare_masks(mixed.mask, cpu.mask);
  std::printf("  mixed batch of %zu: %zu of %zu mask pixels differ from the CPU reference\n",
              hyps.size(), agreement.differing, agreement.union_pixels);
  // The compute rasteriser applies the reference's rules exactly. llvmpipe's fixed-function
  // rasteriser rounds its own way on a few edge pixels in a million, mixed or not (here 1 pixel
  // of a square, the same in its one-mesh render, which the mixed one equals above).
  if (GetParam() == Rasterizer::kCompute)
    EXPECT_EQ(agreement.differing, 0u);
  else
    EXPECT_LE(agreement.differing, 2 + agreement.union_pixels / 100000);
}

// A table's bookkeeping, and the errors: a hypothesis naming no mesh of the table, an empty
// table, a bad mesh among good ones.
// llvmpipe ends shader loops after 65,535 iterations, and the compute rasteriser, which loops
// over a mesh's triangles in one workgroup per hypothesis, silently dropped triangles of meshes
// beyond about 500,000 (a 1M-triangle sphere lost 13% of its mask; docs/engine.md, "Limits").
// On a CPU device such a mesh is refused, naming what to use instead; the fixed-function
// rasterisers draw it.
TEST_P(BatchRendererTest, MeshesBeyondTheLoopBudgetAreRefusedOnCpuDevices) {
  if (!ctx().is_cpu_device()) GTEST_SKIP() << "the loop limit is llvmpipe's";
  Mesh big;
  big.name = "big";
  big.positions = {{-10, -10, 0}, {10, -10, 0}, {0, 10, 0}};
  big.normals.assign(3, {0, 0, -1});
  big.colors.assign(3, {1, 1, 1});
  for (size_t t = 0; t <= GpuMeshTable::kCpuDeviceMaxMeshElements; ++t)
    big.indices.insert(big.indices.end(), {0, 1, 2});
  GpuMeshTable table(ctx(), big);
  BatchRenderer renderer(ctx(), {.width = 32, .height = 32, .max_batch = 1, .rasterizer = GetParam()});
  Hypothesis h;
  h.pose.t = {0, 0, 500};
  h.K = {100, 100, 16, 16};
  const auto draw = [&] {
    ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { renderer.record(cmd, table, std::span(&h, 1)); });
  };
  if (GetParam() != Rasterizer::kCompute) {
    EXPECT_NO_THROW(draw());
    return;
  }
  try {
    draw();
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("mesh 'big' has 400001 triangles"), std::string::npos) << message;
    EXPECT_NE(message.find("--raster pipeline"), std::string::npos) << message;
  }
}

TEST_P(BatchRendererTest, BadMeshIndexIsRejectedWithAMessage) {
  const std::vector<Mesh> meshes{testing::object_mesh(), testing::camera_facing_square()};
  GpuMeshTable table(ctx(), meshes);
  EXPECT_EQ(table.size(), 2u);
  EXPECT_EQ(table.name(1), "square");
  EXPECT_EQ(table.vertex_count(1), 4u);
  EXPECT_EQ(table.triangle_count(1), 2u);
  EXPECT_EQ(table.max_triangle_count(), testing::object_mesh().triangle_count());
  EXPECT_EQ(table.triangle_count(), testing::object_mesh().triangle_count() + 2);
  EXPECT_FALSE(table.textured());
  BatchRenderer renderer(ctx(), {.width = 64, .height = 64, .max_batch = 4, .rasterizer = GetParam()});
  auto hyps = random_views(testing::object_mesh(), 3, 64, 64, 0.8, 12);
  hyps[1].mesh = 1;
  for (int bad : {2, -1}) {
    hyps[2].mesh = bad;
    try {
      ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { renderer.record(cmd, table, hyps); });
      FAIL() << "mesh index " << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find("hypothesis 2"), std::string::npos) << message;
      EXPECT_NE(message.find("mesh " + std::to_string(bad)), std::string::npos) << message;
      EXPECT_NE(message.find("2 meshes"), std::string::npos) << message;
    }
  }
  EXPECT_THROW(cpu_rasterize(meshes, hyps, 64, 64), std::invalid_argument);
  EXPECT_THROW(GpuMeshTable(ctx(), std::span<const Mesh>()), std::invalid_argument);
  std::vector<Mesh> with_broken = meshes;
  with_broken[1].name = "broken";
  with_broken[1].indices.push_back(99);
  with_broken[1].indices.push_back(0);
  with_broken[1].indices.push_back(1);
  try {
    GpuMeshTable broken(ctx(), with_broken);
    FAIL() << "bad mesh accepted";
  } catch (const MeshError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("entry 1"), std::string::npos) << message;
    EXPECT_NE(message.find("broken"), std::string::npos) << message;
  }
}

INSTANTIATE_TEST_SUITE_P(Rasterizers, BatchRendererTest,
                         ::testing::Values(Rasterizer::kCompute, Rasterizer::kPipeline,
                                           Rasterizer::kPipelineLayers),
                         [](const auto& info) { return to_string(info.param); });

}  // namespace
}  // namespace posefree
