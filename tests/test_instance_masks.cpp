// Data without ground truth: a split opened from the estimates refined (BopDataset::open_estimates)
// and mask files matched to them by box (envs/instance_masks.h), against hand-computed boxes and
// assignments.
#include "envs/instance_masks.h"

#include <fstream>
#include <string>

#include <gtest/gtest.h>

#include <fmt/format.h>

#include "engine/image_io.h"
#include "envs/episode_source.h"
#include "tests/estimates_scene.h"
#include "tests/scratch_dir.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

TEST(InstanceMasks, BoxIouIsHandComputed) {
  EXPECT_DOUBLE_EQ(box_iou({0, 0, 10, 10}, {5, 0, 10, 10}), 50.0 / 150.0);
  EXPECT_DOUBLE_EQ(box_iou({0, 0, 10, 10}, {0, 0, 10, 10}), 1.0);
  EXPECT_DOUBLE_EQ(box_iou({0, 0, 10, 10}, {10, 0, 10, 10}), 0.0);  // touching edges share no pixel
  EXPECT_DOUBLE_EQ(box_iou({0, 0, 0, 0}, {0, 0, 10, 10}), 0.0);
}

TEST(InstanceMasks, ProjectedModelBoxIsTheModelBoxCornersInPixels) {
  // A 60 mm cube centred on the axis 500 mm away, f = 100: its near face (z = 470) spans
  // 32 +- 100 * 30 / 470 = [25.62, 38.38] px, i.e. pixels 26..38; v the same about 24.
  BopObjectInfo cube{.obj_id = 1, .min = glm::dvec3(-30), .size = glm::dvec3(60)};
  const Intrinsics K{.fx = 100, .fy = 100, .cx = 32, .cy = 24};
  const Pose at_500{glm::dmat3(1.0), glm::dvec3(0, 0, 500)};
  EXPECT_EQ(projected_model_box(cube, at_500, K, 64, 48), (BoundingBox{26, 18, 13, 13}));
  // Clipped to the image; empty behind the camera or outside.
  // 150 mm to the left: u from 32 - 100 * 180 / 470 = -6.3 (clipped to 0) to 32 - 100 * 120 / 530
  // = 9.36, pixels 0..9.
  EXPECT_EQ(projected_model_box(cube, {glm::dmat3(1.0), glm::dvec3(-150, 0, 500)}, K, 64, 48),
            (BoundingBox{0, 18, 10, 13}));
  EXPECT_EQ(projected_model_box(cube, {glm::dmat3(1.0), glm::dvec3(0, 0, -500)}, K, 64, 48), BoundingBox{});
  EXPECT_EQ(projected_model_box(cube, {glm::dmat3(1.0), glm::dvec3(2000, 0, 500)}, K, 64, 48), BoundingBox{});
}

TEST(InstanceMasks, EachInstanceTakesTheUnusedMaskItOverlapsMostInPriorityOrder) {
  const std::vector<BoundingBox> masks{{0, 0, 10, 10}, {8, 0, 10, 10}, {100, 100, 5, 5}};
  // The first instance sits between masks 0 and 1 but nearer 1; the second is nearest 1 too and,
  // coming second, gets 0; the third overlaps nothing.
  const std::vector<BoundingBox> instances{{6, 0, 10, 10}, {7, 0, 10, 10}, {50, 50, 5, 5}};
  EXPECT_EQ(match_boxes(instances, masks), (std::vector<int>{1, 0, -1}));
  // More instances than masks (several estimates of one object): once all are taken, the best of all.
  EXPECT_EQ(match_boxes(std::vector<BoundingBox>{{0, 0, 10, 10}, {1, 0, 10, 10}}, std::vector<BoundingBox>{{0, 0, 10, 10}}),
            (std::vector<int>{0, 0}));
  // A second estimate of an instance whose only unused mask is elsewhere takes the used one it
  // overlaps, not nothing.
  EXPECT_EQ(match_boxes(std::vector<BoundingBox>{{0, 0, 10, 10}, {1, 0, 10, 10}},
                        std::vector<BoundingBox>{{0, 0, 10, 10}, {100, 100, 5, 5}}),
            (std::vector<int>{0, 0}));
  EXPECT_EQ(match_boxes(instances, {}), (std::vector<int>{-1, -1, -1}));
}

// A scene without ground truth: rgb, scene_camera.json and two instance masks whose names say
// nothing of which estimate they belong to.
class WithoutGroundTruth : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::write_estimates_scene(root_);
    // Two squares: around u = 12 (an object at x = -100 mm) and u = 52 (x = +100 mm).
    write_square("000000_000009.png", 6, 18);
    write_square("000000_000005.png", 46, 58);
  }

  void write(const std::string& relative, const std::string& text) const { testing::write_text(root_, relative, text); }
  void write_square(const std::string& name, int x0, int x1) const {
    std::vector<uint8_t> mask(64 * 48, 0);
    for (int y = 18; y <= 30; ++y)
      for (int x = x0; x <= x1; ++x) mask[size_t(y) * 64 + x] = 255;
    fs::create_directories(root_ / "masks/000001");
    write_png(root_ / "masks/000001" / name, mask, 64, 48, 1);
  }
  static BopResult estimate(int line, int obj_id, double score, double x) {
    return testing::scene_estimate(line, obj_id, score, x);
  }

  testing::ScratchDir scratch_{"posefree_instances"};
  const fs::path root_ = scratch_.path();
};

TEST_F(WithoutGroundTruth, TheEstimatesAreTheInstancesAndMasksGoToTheOnesTheyOverlap) {
  EXPECT_FALSE(split_has_ground_truth(root_, "test"));
  const std::vector<BopResult> estimates{estimate(2, 1, 0.5, 100), estimate(3, 2, 0.9, -95), estimate(4, 7, 1, 0)};
  BopDataset d = BopDataset::open_estimates({.root = root_}, estimates);  // object 7 has no mesh: skipped
  EXPECT_FALSE(d.has_ground_truth());
  ASSERT_EQ(d.images().size(), 1u);
  EXPECT_EQ(d.images()[0].width, 64);
  EXPECT_DOUBLE_EQ(d.images()[0].K.cx, 32);
  const auto annotations = d.annotations();
  ASSERT_EQ(annotations.size(), 2u);
  EXPECT_EQ(annotations[0]->obj_id, 1);  // file order
  EXPECT_EQ(annotations[0]->gt_index, 0);
  EXPECT_FALSE(annotations[0]->has_ground_truth);
  EXPECT_EQ(annotations[0]->pose.t, glm::dvec3(100, 0, 500));
  EXPECT_DOUBLE_EQ(annotations[1]->score, 0.9);

  EXPECT_EQ(match_mask_files(d, [&](int scene) { return root_ / "masks" / fmt::format("{:06d}", scene); }, true), 2u);
  EXPECT_EQ(annotations[0]->mask_visib, root_ / "masks/000001/000000_000005.png");  // the square at u = 52
  EXPECT_EQ(annotations[1]->mask_visib, root_ / "masks/000001/000000_000009.png");
  EXPECT_TRUE(annotations[0]->mask.empty());
}

TEST_F(WithoutGroundTruth, WhatNeedsGroundTruthOrACameraSaysSo) {
  const auto message = [&](const auto& open) -> std::string {
    try {
      open();
    } catch (const std::exception& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_NE(message([&] { BopDataset::open({.root = root_}); }).find("has no ground truth"), std::string::npos);
  BopResult elsewhere = estimate(5, 1, 1, 0);
  elsewhere.im_id = 4;
  const std::string no_camera = message([&] { BopDataset::open_estimates({.root = root_}, std::vector{elsewhere}); });
  EXPECT_NE(no_camera.find("results line 5"), std::string::npos) << no_camera;
  EXPECT_NE(no_camera.find("scene_camera.json"), std::string::npos) << no_camera;
  EXPECT_NE(message([&] { BopDataset::open_estimates({.root = root_}, std::vector{estimate(2, 7, 1, 0)}); })
                .find("none of the 1 estimates"), std::string::npos);
  EXPECT_NE(message([&] { BopDataset::open_estimates({.root = root_, .min_visib_fract = 0.5}, std::vector{estimate(2, 1, 1, 0)}); })
                .find("ground truth"), std::string::npos);
  // Nothing that needs a ground truth takes an estimate for one.
  const BopDataset d = BopDataset::open_estimates({.root = root_}, std::vector{estimate(2, 1, 1, 0)});
  EXPECT_NE(message([&] { noisy_starts(d.annotations(), {}, 1); }).find("no ground truth"), std::string::npos);
  EXPECT_NE(message([&] { EpisodeSource::noisy_ground_truth(d.annotations()); }).find("no ground truth"),
            std::string::npos);
}

}  // namespace
}  // namespace posefree
