// The reward frame: GPU stats against the CPU reference rasteriser in the same frame, the frame's
// placement, given masks, the clipped flag and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/cpu_raster.h"
#include "envs/bop_dataset.h"
#include "envs/mask_scorer.h"
#include "envs/pose_noise.h"
#include "tests/error_message.h"
#include "tests/test_data.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

using testing::object_mesh;

class MaskScorerTest : public testing::VulkanTest {
 protected:
  // Real frames (tests/test_data.h): LM-O's ape, else synthetic images of the toy figure.
  static const BopDataset& data() {
    static const BopDataset d = testing::open_test_dataset(0.8);
    return d;
  }
  const BopImage& image(const BopAnnotation& a) {
    for (const BopImage& im : data().images())
      if (im.scene_id == a.scene_id && im.im_id == a.im_id) return im;
    throw std::logic_error("no image");
  }
};

TEST_F(MaskScorerTest, StatsEqualTheCpuReferenceInTheFrame) {
  const auto anns = data().annotations();
  ASSERT_GE(anns.size(), 3u);
  GpuMeshTable mesh(ctx(), object_mesh());
  const ScorerConfig config;
  MaskScorer scorer(ctx(), mesh, {mesh_bounds(object_mesh())}, config, 3);
  std::vector<TargetRequest> targets;
  for (int i = 0; i < 3; ++i) targets.push_back({.slot = i, .K = image(*anns[i]).K, .pose = anns[i]->pose});
  scorer.set_targets(targets);

  std::mt19937_64 rng(7);
  std::vector<ScoreRequest> requests;
  for (int k = 0; k < 24; ++k) {
    const int slot = k % 3;
    requests.push_back({slot, perturb_pose(anns[slot]->pose, {.rotation_sd_deg = 6,
                                                             .translation_sd_mm = {6, 6, 15}}, rng)});
  }
  const auto scores = scorer.score(requests);
  for (size_t k = 0; k < requests.size(); ++k) {
    const TargetFrame& f = scorer.target(requests[k].slot);
    const Hypothesis target{anns[requests[k].slot]->pose, f.K_frame};
    const Hypothesis hyp{requests[k].pose, f.K_frame};
    const auto cpu = cpu_rasterize(object_mesh(), std::vector<Hypothesis>{target, hyp}, config.width, config.height,
                                   {.depth = false});
    const MaskStats ref = compute_mask_stats(cpu.mask_of(1), cpu.mask_of(0), config.width, config.height);
    const MaskStats& got = scores[k].stats;
    // The compute rasteriser follows the reference's rules exactly (docs/engine.md); allow a
    // pixel or two for float rounding of the crop intrinsics on edge-on triangles.
    EXPECT_NEAR(got.area, ref.area, 2) << k;
    EXPECT_NEAR(got.intersection, ref.intersection, 2) << k;
    EXPECT_NEAR(got.union_area, ref.union_area, 2) << k;
    EXPECT_NEAR(got.iou(), ref.iou(), 1e-3) << k;
    ASSERT_TRUE(got.centroid && ref.centroid);
    // Returned in full-image pixels: frame pixel centre i sits at window.x + (i + 0.5) * scale.
    const double sx = f.window.width / config.width;
    EXPECT_NEAR(got.centroid->x, f.window.x + (ref.centroid->x + 0.5) * sx - 0.5, 0.05 * sx) << k;
  }
}

// Scoring takes the fused silhouette pass, and the general path for a hypothesis it hands back
// (a triangle across the near plane): either way the numbers are the general path's.
TEST_F(MaskScorerTest, FusedScoringEqualsTheGeneralPathNearPlaneIncluded) {
  const auto anns = data().annotations();
  GpuMeshTable mesh(ctx(), object_mesh());
  MaskScorer fused(ctx(), mesh, {mesh_bounds(object_mesh())}, ScorerConfig{}, 2);
  MaskScorer general(ctx(), mesh, {mesh_bounds(object_mesh())}, ScorerConfig{.fused = false}, 2);
  std::vector<TargetRequest> targets;
  for (int i = 0; i < 2; ++i) targets.push_back({.slot = i, .K = image(*anns[i]).K, .pose = anns[i]->pose});
  fused.set_targets(targets);
  general.set_targets(targets);
  std::mt19937_64 rng(8);
  std::vector<ScoreRequest> requests;
  for (int k = 0; k < 12; ++k)
    requests.push_back({k % 2, perturb_pose(anns[k % 2]->pose, {.rotation_sd_deg = 10,
                                                               .translation_sd_mm = {10, 10, 30}}, rng)});
  Pose close = anns[0]->pose;
  close.t = {0, 0, 30};  // the object's ~100 mm straddle the 10 mm near plane
  requests.push_back({0, close});
  const auto a = fused.score(requests), b = general.score(requests);
  for (size_t k = 0; k < requests.size(); ++k) {
    SCOPED_TRACE("request " + std::to_string(k));
    EXPECT_EQ(a[k].stats.area, b[k].stats.area);
    EXPECT_EQ(a[k].stats.intersection, b[k].stats.intersection);
    EXPECT_EQ(a[k].stats.union_area, b[k].stats.union_area);
    EXPECT_EQ(a[k].stats.centroid, b[k].stats.centroid);
    EXPECT_EQ(a[k].stats.bbox, b[k].stats.bbox);
    EXPECT_EQ(a[k].clipped, b[k].clipped);
  }
  EXPECT_GT(a.back().stats.area, 0u);  // the close pose covers the frame: it was really scored
}

TEST_F(MaskScorerTest, FrameSitsOnTheTargetBoxAndAPoseScoresTheSameInAnyBatch) {
  const auto anns = data().annotations();
  GpuMeshTable mesh(ctx(), object_mesh());
  MaskScorer scorer(ctx(), mesh, {mesh_bounds(object_mesh())}, {}, 2);
  scorer.set_targets(std::vector<TargetRequest>{{.slot = 1, .K = image(*anns[0]).K, .pose = anns[0]->pose}});
  const TargetFrame& f = scorer.target(1);
  // BOP's bbox_obj is the box of the same silhouette at full resolution; the frame's box is
  // quantised to frame pixels (about 0.7 px here).
  const BoundingBox& gt_box = anns[0]->bbox_obj;
  EXPECT_NEAR(f.box.x, gt_box.x, 2);
  EXPECT_NEAR(f.box.y, gt_box.y, 2);
  EXPECT_NEAR(f.box.width, gt_box.width, 3);
  EXPECT_NEAR(f.box.height, gt_box.height, 3);
  EXPECT_NEAR(f.window.height, 2.0 * std::max(double(f.box.height), f.box.width * 0.75), 1e-9);
  EXPECT_NEAR(f.window.width / f.window.height, 4.0 / 3.0, 1e-12);

  Pose moved = anns[0]->pose;
  moved.t.x += 5;
  const auto alone = scorer.score(std::vector<ScoreRequest>{{1, moved}});
  const auto in_batch = scorer.score(std::vector<ScoreRequest>{{1, anns[0]->pose}, {1, moved}, {1, moved}});
  EXPECT_EQ(alone[0].stats.intersection, in_batch[1].stats.intersection);
  EXPECT_EQ(alone[0].stats.union_area, in_batch[2].stats.union_area);
  EXPECT_DOUBLE_EQ(in_batch[0].stats.iou(), 1.0);  // the ground truth against its own render
  EXPECT_LT(alone[0].stats.iou(), 1.0);
}

TEST_F(MaskScorerTest, GivenMaskTargetsAreResampledIntoTheirFrame) {
  const auto anns = data().annotations();
  const BopImage& im = image(*anns[0]);
  // A full-image mask of the ground truth, as a mask file would hold it.
  const auto full = cpu_rasterize(object_mesh(), std::vector<Hypothesis>{{anns[0]->pose, im.K}}, im.width,
                                  im.height, {.depth = false});
  GpuMeshTable mesh(ctx(), object_mesh());
  MaskScorer scorer(ctx(), mesh, {mesh_bounds(object_mesh())}, {}, 1);
  scorer.set_targets(std::vector<TargetRequest>{
      {.slot = 0, .K = im.K, .mask = {full.mask_of(0), im.width, im.height}}});
  const MaskStats direct = compute_mask_stats(full.mask_of(0), {}, im.width, im.height);
  EXPECT_EQ(scorer.target(0).box, *direct.bbox);
  EXPECT_NEAR(scorer.target(0).centroid.x, direct.centroid->x, 0.3);
  EXPECT_NEAR(scorer.target(0).centroid.y, direct.centroid->y, 0.3);
  // The ground truth against its own mask, resampled: equal up to the resampling at the outline.
  const auto s = scorer.score(std::vector<ScoreRequest>{{0, anns[0]->pose}});
  EXPECT_GT(s[0].stats.iou(), 0.95);
  EXPECT_FALSE(s[0].clipped);
}

TEST_F(MaskScorerTest, ClippedWhenTheRenderLeavesTheFrame) {
  const auto anns = data().annotations();
  GpuMeshTable mesh(ctx(), object_mesh());
  MaskScorer scorer(ctx(), mesh, {mesh_bounds(object_mesh())}, {}, 1);
  scorer.set_targets(std::vector<TargetRequest>{{.slot = 0, .K = image(*anns[0]).K, .pose = anns[0]->pose}});
  // Half the frame's width to the right: the render's centre on the frame's right edge.
  const Intrinsics K = image(*anns[0]).K;
  const Window frame = frame_around(scorer.target(0).box, ScorerConfig{}.scale);
  Pose far = anns[0]->pose;
  far.t.x += 0.5 * frame.width / K.fx * far.t.z;
  const auto s = scorer.score(std::vector<ScoreRequest>{{0, anns[0]->pose}, {0, far}});
  EXPECT_FALSE(s[0].clipped);
  EXPECT_TRUE(s[1].clipped);
}

TEST_F(MaskScorerTest, BadInputGetsAClearError) {
  const auto anns = data().annotations();
  const Intrinsics K = image(*anns[0]).K;
  GpuMeshTable mesh(ctx(), object_mesh());
  MaskScorer scorer(ctx(), mesh, {mesh_bounds(object_mesh())}, {}, 2);
  auto message = [](auto&& f) { return testing::invalid_argument_message(f); };
  std::vector<uint8_t> empty(640 * 480, 0);
  EXPECT_NE(message([&] { scorer.set_targets(std::vector<TargetRequest>{{.slot = 0, .K = K, .mask = {empty, 640, 480}}}); })
                .find("slot 0 is empty"), std::string::npos);
  EXPECT_NE(message([&] { scorer.set_targets(std::vector<TargetRequest>{{.slot = 0, .K = K, .mask = {empty, 64, 48}}}); })
                .find("bytes"), std::string::npos);
  EXPECT_NE(message([&] { scorer.set_targets(std::vector<TargetRequest>{{.slot = 5, .K = K, .pose = anns[0]->pose}}); })
                .find("slot 5"), std::string::npos);
  Pose away = anns[0]->pose;
  away.t *= 1e4;  // about 10 km away: smaller than a frame pixel
  EXPECT_NE(message([&] { scorer.set_targets(std::vector<TargetRequest>{{.slot = 1, .K = K, .pose = away}}); })
                .find("renders empty"), std::string::npos);
  EXPECT_NE(message([&] { scorer.score(std::vector<ScoreRequest>{{1, anns[0]->pose}}); }).find("no target"),
            std::string::npos);
  scorer.set_targets(std::vector<TargetRequest>{{.slot = 0, .K = K, .pose = anns[0]->pose}});
  Pose nan = anns[0]->pose;
  nan.t.z = std::nan("");
  EXPECT_NE(message([&] { scorer.score(std::vector<ScoreRequest>{{0, nan}}); }).find("not a finite"),
            std::string::npos);
}

}  // namespace
}  // namespace posefree
