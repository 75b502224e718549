// A segmentation's detections as refinement targets (envs/detection_targets.h), on a hand-built
// scene without ground truth: which detection each estimate takes, why one takes none, and the
// target and ignore masks, pixel by pixel.
#include "envs/detection_targets.h"

#include <string>

#include <gtest/gtest.h>

#include "tests/estimates_scene.h"
#include "tests/scratch_dir.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

constexpr int kW = testing::kSceneWidth, kH = testing::kSceneHeight;

// tests/estimates_scene.h's scene: 60 mm cubes at x = +-100 mm project around u = 52 and 12.
class DetectionTargetsTest : public ::testing::Test {
 protected:
  void SetUp() override { testing::write_estimates_scene(root_); }
  static BopResult estimate(int line, int obj_id, double score, double x) {
    return testing::scene_estimate(line, obj_id, score, x);
  }
  // A detection whose mask is the rectangle [x0, x1] x [y0, y1] (inclusive; empty when x1 < x0).
  static Detection rectangle(int index, int obj_id, double score, int x0, int y0, int x1, int y1) {
    std::vector<uint8_t> mask(kW * kH, 0);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) mask[size_t(y) * kW + x] = 255;
    return {.scene_id = 1, .im_id = 0, .obj_id = obj_id, .score = score,
            .box = {x0, y0, std::max(0, x1 - x0 + 1), std::max(0, y1 - y0 + 1)},
            .mask = encode_rle(mask, kW, kH), .index = index};
  }
  static bool inside(int x, int y, int x0, int y0, int x1, int y1) { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }

  testing::ScratchDir scratch_{"posefree_detection_targets"};
  const fs::path root_ = scratch_.path();
};

TEST_F(DetectionTargetsTest, EachEstimateTakesTheOverlappingDetectionOfItsClass) {
  const BopDataset d = BopDataset::open_estimates(
      {.root = root_}, std::vector{estimate(2, 1, 0.9, 100), estimate(3, 2, 0.8, -100), estimate(4, 1, 0.4, 98)});
  const std::vector<Detection> detections{
      rectangle(0, 1, 0.95, 6, 18, 18, 30),   // object 1's class, but where object 2 is: no overlap
      rectangle(1, 1, 0.9, 46, 18, 58, 30),   // object 1, where its estimate is
      rectangle(2, 2, 0.3, 6, 18, 18, 30),    // object 2, below the score threshold
      rectangle(3, 1, 0.99, 46, 18, 45, 30),  // object 1, an empty mask: no target
      rectangle(4, 99, 0.99, 40, 10, 50, 22), // a class without a mesh: only an occluder
  };
  const DetectionTargets targets(d, detections, {.min_score = 0.5});
  const auto a = d.annotations();
  ASSERT_EQ(a.size(), 3u);
  ASSERT_NE(targets.detection_of(*a[0]), nullptr);
  EXPECT_EQ(targets.detection_of(*a[0])->index, 1);
  EXPECT_EQ(targets.reason(*a[0]), NoTarget::kNone);
  EXPECT_EQ(targets.detection_of(*a[1]), nullptr);  // object 2's only detection scores 0.3
  EXPECT_EQ(targets.reason(*a[1]), NoTarget::kNoDetection);
  // A second estimate of the instance, once every detection of the class that overlaps is taken,
  // takes the best-overlapping one again (BOP allows several estimates per instance).
  ASSERT_NE(targets.detection_of(*a[2]), nullptr);
  EXPECT_EQ(targets.detection_of(*a[2])->index, 1);

  // A box-only detection is matched but no target (its filled box may hide other objects).
  Detection box = rectangle(0, 1, 0.9, 46, 18, 58, 30);
  box.mask.reset();
  const DetectionTargets boxes(d, {box});
  EXPECT_EQ(boxes.reason(*a[0]), NoTarget::kBoxOnly);
  EXPECT_THROW(boxes.masks_of(*a[0], kW, kH), std::invalid_argument);

  // An estimate whose class's detections are all elsewhere overlaps none.
  const BopDataset far = BopDataset::open_estimates({.root = root_}, std::vector{estimate(2, 1, 0.9, 0)});
  const DetectionTargets none(far, {rectangle(0, 1, 0.9, 0, 0, 3, 3)});
  EXPECT_EQ(none.reason(*far.annotations()[0]), NoTarget::kNoOverlap);
  EXPECT_THROW(none.masks_of(*far.annotations()[0], kW, kH), std::invalid_argument);
}

TEST_F(DetectionTargetsTest, TargetIsTheMaskAndItsEdgeBandAndOtherDetectionsMayHideTheObject) {
  const BopDataset d = BopDataset::open_estimates({.root = root_}, std::vector{estimate(2, 1, 0.9, 100)});
  const std::vector<Detection> detections{
      rectangle(0, 1, 0.9, 26, 10, 58, 40),  // the target: 33 x 31 px
      rectangle(1, 99, 0.99, 0, 0, 30, 20),  // an occluder of another class, overlapping the target
      rectangle(2, 5, 0.2, 0, 40, 10, 47),   // below the occluders' threshold
  };
  // The band: 0.1 x 33 px = 3 px outside the target's outline.
  const DetectionTargets targets(d, detections, {.min_score = 0.5, .occluder_min_score = 0.5, .edge_band = 0.1});
  const DetectionTargets::Masks m = targets.masks_of(*d.annotations()[0], kW, kH);
  ASSERT_EQ(m.target.size(), size_t(kW * kH));
  ASSERT_EQ(m.ignore.size(), size_t(kW * kH));
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      SCOPED_TRACE("pixel " + std::to_string(x) + ", " + std::to_string(y));
      const bool target = inside(x, y, 26, 10, 58, 40);
      const bool band = inside(x, y, 23, 7, 61, 43) && !target;
      const bool occluder = inside(x, y, 0, 0, 30, 20);
      EXPECT_EQ(m.target[size_t(y) * kW + x] != 0, target);
      EXPECT_EQ(m.ignore[size_t(y) * kW + x] != 0, !target && (band || occluder));
    }

  // Without a band or other detections nothing is ignored.
  const DetectionTargets alone(d, {detections[0]}, {.edge_band = 0});
  const DetectionTargets::Masks e = alone.masks_of(*d.annotations()[0], kW, kH);
  EXPECT_EQ(std::count(e.ignore.begin(), e.ignore.end(), 255), 0);
  EXPECT_EQ(std::count(e.target.begin(), e.target.end(), 255), 33 * 31);

  // A small mask's band is at least a pixel: 0.04 x 13 px rounds to 1.
  const DetectionTargets small(d, {rectangle(0, 1, 0.9, 46, 18, 58, 30)}, {.edge_band = 0.04});
  const DetectionTargets::Masks t = small.masks_of(*d.annotations()[0], kW, kH);
  EXPECT_EQ(std::count(t.ignore.begin(), t.ignore.end(), 255), 15 * 15 - 13 * 13);
}

TEST_F(DetectionTargetsTest, ASegmentationOfAnotherSizeIsRefusedNamingTheDetection) {
  const BopDataset d = BopDataset::open_estimates({.root = root_}, std::vector{estimate(2, 1, 0.9, 100)});
  Detection wrong = rectangle(7, 1, 0.9, 46, 18, 58, 30);
  wrong.mask = encode_rle(std::vector<uint8_t>(32 * 24, 255), 32, 24);
  try {
    DetectionTargets(d, {wrong}, {}, "dets.json");
    FAIL() << "no error";
  } catch (const DetectionsError& e) {
    EXPECT_NE(std::string(e.what()).find("dets.json: detection 7: its segmentation is 32x24"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace posefree
