// compute_mask_stats on small hand-drawn masks whose every number is worked out by hand.
#include "engine/mask_stats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace posefree {
namespace {

// A mask from rows of '#' (inside) and '.' (outside).
std::vector<uint8_t> mask_from(const std::vector<std::string>& rows) {
  std::vector<uint8_t> m;
  for (const std::string& row : rows)
    for (char c : row) m.push_back(c == '#' ? 255 : 0);
  return m;
}

TEST(MaskStats, EmptyMaskAndNoTarget) {
  const std::vector<uint8_t> mask(4 * 3, 0);
  const MaskStats s = compute_mask_stats(mask, {}, 4, 3);
  EXPECT_EQ(s.area, 0u);
  EXPECT_EQ(s.target_area, 0u);
  EXPECT_EQ(s.intersection, 0u);
  EXPECT_EQ(s.union_area, 0u);
  EXPECT_FALSE(s.centroid.has_value());
  EXPECT_FALSE(s.bbox.has_value());
  EXPECT_EQ(s.iou(), 0.0);
  EXPECT_FALSE(std::isnan(s.iou()));
}

TEST(MaskStats, BothMasksEmptyGivesZeroIou) {
  const std::vector<uint8_t> mask(5 * 5, 0), target(5 * 5, 0);
  const MaskStats s = compute_mask_stats(mask, target, 5, 5);
  EXPECT_EQ(s.union_area, 0u);
  EXPECT_EQ(s.iou(), 0.0);
}

TEST(MaskStats, EmptyMaskAgainstTarget) {
  const std::vector<uint8_t> mask(4 * 3, 0);
  const std::vector<uint8_t> target = mask_from({"....", ".##.", "...."});
  const MaskStats s = compute_mask_stats(mask, target, 4, 3);
  EXPECT_EQ(s.area, 0u);
  EXPECT_EQ(s.target_area, 2u);
  EXPECT_EQ(s.intersection, 0u);
  EXPECT_EQ(s.union_area, 2u);
  EXPECT_EQ(s.iou(), 0.0);
  EXPECT_FALSE(s.centroid.has_value());
}

// "No target" (empty span): target area and intersection are 0 and the union is the mask.
TEST(MaskStats, NoTarget) {
  const std::vector<uint8_t> mask = mask_from({"##..", "#...", "...."});
  const MaskStats s = compute_mask_stats(mask, {}, 4, 3);
  EXPECT_EQ(s.area, 3u);
  EXPECT_EQ(s.target_area, 0u);
  EXPECT_EQ(s.intersection, 0u);
  EXPECT_EQ(s.union_area, 3u);
  EXPECT_EQ(s.iou(), 0.0);
}

// A 3x2 mask against a 2x3 target overlapping in a 2x2 block:
// area 6, target 6, intersection 4, union 8, IoU 0.5.
TEST(MaskStats, PartialOverlapCountsWithAndWithoutAnIgnoreRegion) {
  const std::vector<uint8_t> mask = mask_from({
      "......",
      ".###..",
      ".###..",
      "......",
  });
  const std::vector<uint8_t> target = mask_from({
      "......",
      "..##..",
      "..##..",
      "..##..",
  });
  const MaskStats s = compute_mask_stats(mask, target, 6, 4);
  EXPECT_EQ(s.area, 6u);
  EXPECT_EQ(s.target_area, 6u);
  EXPECT_EQ(s.intersection, 4u);
  EXPECT_EQ(s.union_area, 8u);
  EXPECT_DOUBLE_EQ(s.iou(), 0.5);
  // Stats are of the rendered mask, not of the target.
  EXPECT_EQ(s.bbox, (BoundingBox{1, 1, 3, 2}));

  // An ignore region over the mask's left column and one target pixel: the two rendered pixels
  // there leave the union (8 -> 6), the target pixel stays in it (a target pixel is never
  // ignored), area and box are the rendered mask's as before. IoU 4 / 6.
  const std::vector<uint8_t> ignore = mask_from({
      "......",
      ".#....",
      ".#.#..",
      "......",
  });
  const MaskStats ig = compute_mask_stats(mask, target, 6, 4, ignore);
  EXPECT_EQ(ig.area, 6u);
  EXPECT_EQ(ig.target_area, 6u);
  EXPECT_EQ(ig.intersection, 4u);
  EXPECT_EQ(ig.union_area, 6u);
  EXPECT_DOUBLE_EQ(ig.iou(), 4.0 / 6.0);
  EXPECT_EQ(ig.bbox, s.bbox);
  EXPECT_THROW(compute_mask_stats(mask, target, 6, 4, std::vector<uint8_t>(5)), std::invalid_argument);
}

TEST(MaskStats, IdenticalMasksGiveIouOne) {
  const std::vector<uint8_t> mask = mask_from({".#.", "###", ".#."});
  const MaskStats s = compute_mask_stats(mask, mask, 3, 3);
  EXPECT_EQ(s.intersection, 5u);
  EXPECT_EQ(s.union_area, 5u);
  EXPECT_EQ(s.iou(), 1.0);
}

// An L: pixels (1,1), (1,2), (1,3), (2,3), (3,3) in (x, y).
// Centroid x = (1+1+1+2+3)/5 = 1.6, y = (1+2+3+3+3)/5 = 2.4; box from (1,1), 3 wide, 3 tall.
TEST(MaskStats, CentroidAndBoxOfAnL) {
  const std::vector<uint8_t> mask = mask_from({
      ".....",
      ".#...",
      ".#...",
      ".###.",
      ".....",
  });
  const MaskStats s = compute_mask_stats(mask, {}, 5, 5);
  EXPECT_EQ(s.area, 5u);
  ASSERT_TRUE(s.centroid.has_value());
  EXPECT_DOUBLE_EQ(s.centroid->x, 1.6);
  EXPECT_DOUBLE_EQ(s.centroid->y, 2.4);
  ASSERT_TRUE(s.bbox.has_value());
  EXPECT_EQ(*s.bbox, (BoundingBox{1, 1, 3, 3}));
}

// A single pixel at the far corner: centroid is the pixel itself (OpenCV coordinates), box 1x1.
TEST(MaskStats, SinglePixelAtCorner) {
  std::vector<uint8_t> mask(7 * 4, 0);
  mask[3 * 7 + 6] = 255;
  const MaskStats s = compute_mask_stats(mask, {}, 7, 4);
  EXPECT_EQ(s.area, 1u);
  EXPECT_EQ(*s.centroid, glm::dvec2(6, 3));
  EXPECT_EQ(*s.bbox, (BoundingBox{6, 3, 1, 1}));
}

TEST(MaskStats, AnyNonzeroByteIsInside) {
  const std::vector<uint8_t> mask = {0, 1, 128, 255};
  const std::vector<uint8_t> target = {7, 0, 1, 0};
  const MaskStats s = compute_mask_stats(mask, target, 4, 1);
  EXPECT_EQ(s.area, 3u);
  EXPECT_EQ(s.target_area, 2u);
  EXPECT_EQ(s.intersection, 1u);
  EXPECT_EQ(s.union_area, 4u);
}

TEST(MaskStats, SizeMismatchThrows) {
  const std::vector<uint8_t> mask(12, 0), small(11, 0), big(13, 0);
  EXPECT_THROW(compute_mask_stats(small, {}, 4, 3), std::invalid_argument);
  EXPECT_THROW(compute_mask_stats(big, {}, 4, 3), std::invalid_argument);
  EXPECT_THROW(compute_mask_stats(mask, small, 4, 3), std::invalid_argument);
  EXPECT_THROW(compute_mask_stats(mask, big, 4, 3), std::invalid_argument);
  EXPECT_NO_THROW(compute_mask_stats(mask, mask, 4, 3));
}

}  // namespace
}  // namespace posefree
