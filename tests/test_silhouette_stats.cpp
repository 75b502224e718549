// The fused silhouette pass equals the general path (BatchRenderer + MaskReducer, itself tested
// against the CPU reference) exactly, statistic for statistic, on every kind of batch, and
// hands back the hypotheses it cannot score (triangles to clip, triangles 128 px or more across,
// work beyond the loop budget) instead of guessing.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "engine/mask_reducer.h"
#include "engine/mesh_lod.h"
#include "engine/silhouette_stats.h"
#include "engine/target_masks.h"
#include "engine/views.h"
#include "tests/gpu_test_util.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

class SilhouetteStatsTest : public testing::VulkanTest {
 protected:
  // testing::random_targets as one upload.
  static std::vector<uint8_t> random_targets(int count, int width, int height, uint32_t seed) {
    std::vector<uint8_t> all;
    for (const auto& m : testing::random_targets(count, width, height, seed)) all.insert(all.end(), m.begin(), m.end());
    return all;
  }

  // The general path's statistics of `hyps` against `targets`.
  std::vector<MaskStats> general(std::span<const Mesh> meshes, const std::vector<Hypothesis>& hyps,
                                 const TargetMasks& targets) {
    GpuMeshTable table(ctx(), meshes);
    BatchRenderer renderer(ctx(), {.width = targets.width(), .height = targets.height(),
                                   .max_batch = int(hyps.size())});
    MaskReducer reducer(ctx(), renderer, &targets);
    ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, table, hyps);
      reducer.record(cmd);
    });
    return reducer.results();
  }

  std::vector<std::optional<MaskStats>> fused(std::span<const Mesh> meshes,
                                              const std::vector<Hypothesis>& hyps,
                                              const TargetMasks& targets) {
    GpuMeshTable table(ctx(), meshes);
    SilhouetteStats pass(ctx(), targets, int(hyps.size()));
    ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { pass.record(cmd, table, hyps); });
    return pass.results();
  }

  // Every hypothesis: the fused pass scored it and agrees with the general path exactly.
  void expect_equal(std::span<const Mesh> meshes, const std::vector<Hypothesis>& hyps,
                    const TargetMasks& targets, size_t min_drawn = 0) {
    const auto want = general(meshes, hyps, targets);
    const auto got = fused(meshes, hyps, targets);
    ASSERT_EQ(got.size(), want.size());
    size_t drawn = 0;
    for (size_t i = 0; i < hyps.size(); ++i) {
      SCOPED_TRACE("hypothesis " + std::to_string(i));
      ASSERT_TRUE(got[i].has_value());
      const MaskStats& g = *got[i];
      EXPECT_EQ(g.area, want[i].area);
      EXPECT_EQ(g.target_area, want[i].target_area);
      EXPECT_EQ(g.intersection, want[i].intersection);
      EXPECT_EQ(g.union_area, want[i].union_area);
      EXPECT_EQ(g.bbox, want[i].bbox);
      EXPECT_EQ(g.centroid, want[i].centroid);
      drawn += g.area > 0;
    }
    // Enough of the batch was in view for this to have compared masks (by default, most of it).
    EXPECT_GE(drawn, min_drawn ? min_drawn : hyps.size() / 2 + 1);
  }

  // Mesh m seen so that its X and Y in mm are edge coordinates in px (pixel i's sample at
  // i + 0.5), every other one against target 0.
  static Hypothesis edge_coordinate_view(int m) {
    Hypothesis h;
    h.pose.t = {0, 0, 1000};
    h.K = {1000, 1000, -0.5, -0.5};
    h.mesh = m;
    h.target = m % 2 - 1;
    return h;
  }

  // With `ignore`, every target also has an ignore region (discs that overlap it).
  void check_views(const Mesh& mesh, int n, int width, int height, uint32_t seed, bool ignore = false) {
    const int target_count = 4;
    TargetMasks targets(ctx(), width, height, target_count);
    targets.upload(0, random_targets(target_count, width, height, seed),
                   ignore ? random_targets(target_count, width, height, seed + 100) : std::vector<uint8_t>{});
    auto hyps = random_views(mesh, n, width, height, 0.8, seed);
    for (int i = 0; i < n; ++i) hyps[i].target = i % (target_count + 1) - 1;  // -1: none
    expect_equal(std::span(&mesh, 1), hyps, targets);
  }
};

TEST_F(SilhouetteStatsTest, FullMeshEqualsTheGeneralPath) {
  check_views(testing::object_mesh(), 64, 128, 96, 1);
}

// Widths that are not a multiple of 32 leave a partial last word in every row.
TEST_F(SilhouetteStatsTest, IgnoreRegionsEqualTheGeneralPath) {
  check_views(testing::object_mesh(), 64, 100, 75, 21, true);
}

TEST_F(SilhouetteStatsTest, PartialWordsEqualTheGeneralPath) {
  check_views(testing::object_mesh(), 16, 100, 75, 2);
  check_views(testing::object_mesh(), 8, 33, 31, 3);
}

TEST_F(SilhouetteStatsTest, LargestRasterAndLodMeshEqualTheGeneralPath) {
  check_views(testing::object_mesh(), 8, 256, 256, 4);
  check_views(simplify_mesh(testing::object_mesh(), 1024), 128, 128, 96, 5);  // its vertices fit shared memory
}

// Several meshes in one batch, in no order: each hypothesis draws its own.
TEST_F(SilhouetteStatsTest, MixedMeshesEqualTheGeneralPath) {
  const std::vector<Mesh> meshes{testing::object_mesh(), testing::second_object_mesh(),
                                 simplify_mesh(testing::object_mesh(), 512), testing::camera_facing_square()};
  std::vector<Hypothesis> hyps;
  std::mt19937 rng(6);
  for (int i = 0; i < 48; ++i) {
    const int m = int(rng() % meshes.size());
    Hypothesis h = random_views(meshes[m], 1, 128, 96, 0.8, 100 + i)[0];
    h.mesh = m;
    h.target = i % 3 - 1;
    hyps.push_back(h);
  }
  TargetMasks targets(ctx(), 128, 96, 2);
  targets.upload(0, random_targets(2, 128, 96, 7));
  expect_equal(meshes, hyps, targets);
}

// Triangles up to 120 px across, cut by the raster's edges, are scored exactly (32-bit edge
// functions); those 128 px or more across are handed back (nullopt) for the general path, whose
// 64-bit edge functions draw any triangle. X and Y in mm are edge coordinates in px here.
TEST_F(SilhouetteStatsTest, LargeTrianglesAreScoredOrHandedBack) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> small(-40.0f, 80.0f), huge(-300.0f, 360.0f);
  std::vector<Mesh> singles;
  std::vector<Hypothesis> hyps;
  std::vector<bool> too_large;
  while (singles.size() < 60) {
    const bool large = singles.size() >= 40;
    std::array<glm::vec3, 3> corners;
    for (auto& c : corners)  // braces: x is drawn before y
      c = large ? glm::vec3{huge(rng), huge(rng), 0.0f} : glm::vec3{small(rng), small(rng), 0.0f};
    const auto [x0, x1] = std::minmax({corners[0].x, corners[1].x, corners[2].x});
    const auto [y0, y1] = std::minmax({corners[0].y, corners[1].y, corners[2].y});
    if (large && std::max(x1 - x0, y1 - y0) < 130.0f) continue;  // clear of the 128 px bound
    singles.push_back(testing::triangle_soup({corners}));
    too_large.push_back(large);
    Hypothesis h;
    h.pose.t = {0, 0, 1000};
    h.K = {1000, 1000, -0.5, -0.5};
    h.mesh = int(singles.size()) - 1;
    h.target = 0;
    hyps.push_back(h);
  }
  TargetMasks targets(ctx(), 64, 64, 1);
  targets.upload(0, random_targets(1, 64, 64, 9));
  const auto want = general(singles, hyps, targets);
  const auto got = fused(singles, hyps, targets);
  int scored = 0, handed_back = 0;
  for (size_t i = 0; i < hyps.size(); ++i) {
    SCOPED_TRACE("triangle " + std::to_string(i));
    if (too_large[i] && want[i].area > 0) {  // a huge triangle over part of the raster
      EXPECT_FALSE(got[i].has_value());
      handed_back += !got[i].has_value();
      continue;
    }
    if (too_large[i]) continue;  // wholly outside: either answer is right
    ASSERT_TRUE(got[i].has_value());
    EXPECT_EQ(got[i]->area, want[i].area);
    EXPECT_EQ(got[i]->intersection, want[i].intersection);
    EXPECT_EQ(got[i]->union_area, want[i].union_area);
    EXPECT_EQ(got[i]->bbox, want[i].bbox);
    EXPECT_EQ(got[i]->centroid, want[i].centroid);
    scored += want[i].area > 0;
  }
  EXPECT_GE(scored, 25);       // most of the 40 small ones cover part of the raster
  EXPECT_GE(handed_back, 3);  // and some of the 20 huge ones
}

// Targets rendered from poses into their slots are packed on the device: a hypothesis at its
// target's pose overlaps it exactly.
TEST_F(SilhouetteStatsTest, StoredTargetsArePackedForThePass) {
  const int w = 96, h = 72;
  auto poses = random_views(testing::object_mesh(), 3, w, h, 0.8, 10);
  GpuMeshTable table(ctx(), testing::object_mesh());
  BatchRenderer renderer(ctx(), {.width = w, .height = h, .max_batch = 3});
  TargetMasks targets(ctx(), w, h, 4);
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    renderer.record(cmd, table, poses);
    targets.record_store(cmd, renderer, 1);
  });
  for (int i = 0; i < 3; ++i) poses[i].target = i + 1;
  const auto got = fused(std::span(&testing::object_mesh(), 1), poses, targets);
  for (const auto& s : got) {
    ASSERT_TRUE(s.has_value());
    EXPECT_GT(s->area, 100u);
    EXPECT_EQ(s->intersection, s->area);
    EXPECT_EQ(s->union_area, s->area);
  }
}

// A hypothesis with a triangle across the near plane is handed back (nullopt) for the general
// path; the rest of its batch is scored as usual, and wholly hidden ones score an empty mask.
TEST_F(SilhouetteStatsTest, TrianglesToClipAreHandedBack) {
  auto hyps = random_views(testing::object_mesh(), 4, 128, 96, 0.8, 11);
  hyps[1].pose.t = {0, 0, 20};    // the ape (about 100 mm) straddles the 10 mm near plane
  hyps[2].pose.t.z = -hyps[2].pose.t.z;  // wholly behind the camera: nothing to clip, nothing drawn
  for (auto& h : hyps) h.target = -1;
  TargetMasks targets(ctx(), 128, 96, 1);
  const auto got = fused(std::span(&testing::object_mesh(), 1), hyps, targets);
  const auto want = general(std::span(&testing::object_mesh(), 1), hyps, targets);
  EXPECT_FALSE(got[1].has_value());
  ASSERT_TRUE(got[0] && got[2] && got[3]);
  EXPECT_EQ(got[2]->area, 0u);
  EXPECT_FALSE(got[2]->centroid.has_value());
  EXPECT_EQ(got[0]->area, want[0].area);
  EXPECT_EQ(got[3]->area, want[3].area);
}

// Vertices on sample centres put samples exactly on edges (an edge function of 0) on many rows:
// there the row span's float estimate of a bound may land one sample off either way, and only
// the exact correction keeps the top-left rule. X and Y in mm are edge coordinates in px.
TEST_F(SilhouetteStatsTest, SamplesOnEdgesEqualTheGeneralPath) {
  std::mt19937 rng(15);
  std::uniform_int_distribution<int> sample(0, 63), offset(-24, 24);
  std::vector<Mesh> meshes;
  std::vector<Hypothesis> hyps;
  for (int m = 0; m < 24; ++m) {
    std::vector<std::array<glm::vec3, 3>> triangles;
    for (int t = 0; t < 48; ++t) {
      const int x = sample(rng), y = sample(rng);
      std::array<glm::vec3, 3> corners;
      for (auto& c : corners) c = glm::vec3(x + offset(rng) + 0.5f, y + offset(rng) + 0.5f, 0);
      triangles.push_back(corners);
    }
    meshes.push_back(testing::triangle_soup(triangles));
    hyps.push_back(edge_coordinate_view(m));
  }
  TargetMasks targets(ctx(), 64, 64, 1);
  targets.upload(0, random_targets(1, 64, 64, 16));
  expect_equal(meshes, hyps, targets, hyps.size());
}

// A closed surface is drawn by one screen winding only (engine/silhouette_order.h); its mask must
// not change. Each mesh: two fans over one random closed loop of sample centres, possibly
// self-intersecting, from two random sample centres, the second fan wound the other way. Their
// sum is closed, and positive and negative triangles overlap everywhere, many with edges through
// samples. X and Y in mm are edge coordinates in px.
TEST_F(SilhouetteStatsTest, ClosedSurfacesDrawOneWindingAndEqualTheGeneralPath) {
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> sample(0, 63), corners(3, 12);
  auto centre = [&] { return glm::vec3(sample(rng) + 0.5f, sample(rng) + 0.5f, 0); };
  std::vector<Mesh> meshes;
  std::vector<Hypothesis> hyps;
  for (int m = 0; m < 24; ++m) {
    std::vector<glm::vec3> loop(size_t(corners(rng)));
    for (glm::vec3& v : loop) v = centre();
    const glm::vec3 p = centre(), q = centre();
    std::vector<std::array<glm::vec3, 3>> triangles;
    for (size_t k = 0; k < loop.size(); ++k) {
      const glm::vec3 a = loop[k], b = loop[(k + 1) % loop.size()];
      triangles.push_back({p, a, b});
      triangles.push_back({q, b, a});
    }
    meshes.push_back(testing::triangle_soup(triangles));
    hyps.push_back(edge_coordinate_view(m));
  }
  GpuMeshTable table(ctx(), meshes);
  for (int m = 0; m < int(meshes.size()); ++m) EXPECT_EQ(table.entry(m).closed_surface, 1u) << m;
  TargetMasks targets(ctx(), 64, 64, 1);
  targets.upload(0, random_targets(1, 64, 64, 18));
  expect_equal(meshes, hyps, targets, hyps.size());
}

// The test meshes above are closed surfaces, so those tests compare masks drawn one winding only;
// the square, the soups and (with the LM-O sample) the can are open and drawn whole.
TEST_F(SilhouetteStatsTest, TheTestMeshesAreClosedSurfaces) {
  GpuMeshTable table(ctx(), testing::object_mesh());
  EXPECT_EQ(table.entry(0).closed_surface, 1u);
  GpuMeshTable square(ctx(), testing::camera_facing_square());
  EXPECT_EQ(square.entry(0).closed_surface, 0u);
}

// Triangles that take a subgroup beyond llvmpipe's loop limit (shaders/raster_fill.glsl) are
// not scored half-drawn: 160 steps of large triangles (116 px, under the fused pass's 128 px
// bound) over the left of the raster (each step about 116 rows of up to 4 words: some 90,000
// iterations), then one step of small squares on the right, which the loops never reached before
// the pass counted its budget. The hypothesis is handed back for the general path, which draws
// them all; the rest of the batch is scored.
TEST_F(SilhouetteStatsTest, TrianglesBeyondTheLoopBudgetAreHandedBack) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<float> jitter(-2, 2);
  std::vector<std::array<glm::vec3, 3>> triangles;
  for (int i = 0; i < 64 * 160; ++i)  // X, Y: pixels from the raster's centre
    triangles.push_back({glm::vec3(-126 + jitter(rng), -94 + jitter(rng), 0),
                         glm::vec3(-10 + jitter(rng), -94 + jitter(rng), 0),
                         glm::vec3(-126 + jitter(rng), 22 + jitter(rng), 0)});
  for (int i = 0; i < 64; ++i) {
    const float x = 70 + 7 * (i % 8), y = -90 + 22 * (i / 8);
    triangles.push_back({glm::vec3(x, y, 0), glm::vec3(x + 5, y, 0), glm::vec3(x, y + 5, 0)});
  }
  const std::vector<Mesh> meshes{testing::triangle_soup(triangles), testing::camera_facing_square()};
  std::vector<Hypothesis> hyps(2);
  for (int i = 0; i < 2; ++i) {
    hyps[i].pose.t = {0, 0, 1000};
    hyps[i].K = {1000, 1000, 127.5, 95.5};
    hyps[i].mesh = i;
    hyps[i].target = 0;
  }
  TargetMasks targets(ctx(), 256, 192, 1);
  targets.upload(0, random_targets(1, 256, 192, 14));
  const auto got = fused(meshes, hyps, targets);
  const auto want = general(meshes, hyps, targets);
  EXPECT_FALSE(got[0].has_value()) << "scored " << got[0]->area << " of " << want[0].area << " pixels";
  ASSERT_TRUE(got[1].has_value());
  EXPECT_EQ(got[1]->area, want[1].area);
  EXPECT_EQ(got[1]->intersection, want[1].intersection);
}

TEST_F(SilhouetteStatsTest, BadInputGetsAClearError) {
  EXPECT_FALSE(SilhouetteStats::supports(1024, 1024));
  EXPECT_TRUE(SilhouetteStats::supports(160, 120));
  TargetMasks big(ctx(), 1024, 1024, 1);
  EXPECT_THROW(SilhouetteStats(ctx(), big, 4), std::invalid_argument);
  TargetMasks targets(ctx(), 64, 64, 2);
  EXPECT_THROW(SilhouetteStats(ctx(), targets, 0), std::invalid_argument);
  SilhouetteStats pass(ctx(), targets, 2);
  GpuMeshTable table(ctx(), testing::object_mesh());
  auto hyps = random_views(testing::object_mesh(), 1, 64, 64, 0.8, 12);
  hyps[0].target = 2;  // only 0 and 1 exist
  EXPECT_THROW(ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { pass.record(cmd, table, hyps); }),
               std::invalid_argument);
  hyps[0].target = 0;
  hyps[0].mesh = 1;  // a table of one mesh
  EXPECT_THROW(ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { pass.record(cmd, table, hyps); }),
               std::invalid_argument);
  hyps[0].mesh = 0;
  const std::vector<Hypothesis> three(3, hyps[0]);
  EXPECT_THROW(ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) { pass.record(cmd, table, three); }),
               std::invalid_argument);
}

}  // namespace
}  // namespace posefree
