// PFRL's reward (envs/reward.h): the IoU shaping f as printed and its continuous variant, the
// centring and goal terms, and the weighted total.
#include "envs/reward.h"

#include <gtest/gtest.h>

#include <cmath>

namespace posefree {
namespace {

// Mask stats with IoU intersection / union and the given rendered centroid (empty: empty mask).
MaskStats stats(uint32_t intersection, uint32_t union_area,
                std::optional<glm::dvec2> centroid = {}) {
  MaskStats s;
  s.intersection = intersection;
  s.union_area = union_area;
  s.area = centroid ? union_area : 0;
  s.centroid = centroid;
  return s;
}

TEST(Reward, PrintedShapingHandComputed) {
  const RewardConfig c;
  EXPECT_DOUBLE_EQ(iou_shaping(0.3, c), 0.3);                       // x below X_thr
  EXPECT_NEAR(iou_shaping(0.5, c), 3.8 * 0.25 - 1.8 * 0.5, 1e-15);  // 0.95 - 0.9 = 0.05
  EXPECT_NEAR(iou_shaping(0.5, c), 0.05, 1e-15);
  EXPECT_NEAR(iou_shaping(std::nextafter(0.5, 0.0), c), 0.5, 1e-15);    // the drop at X_thr
  EXPECT_NEAR(iou_shaping(0.98, c), 3.8 * 0.9604 - 1.8 * 0.98, 1e-12);  // 3.64952 - 1.764
  EXPECT_NEAR(iou_shaping(0.98, c), 1.88552, 1e-12);
  EXPECT_NEAR(iou_shaping(1.0, c), 2.0, 1e-15);
}

TEST(Reward, IouTermIsTheShapingDifference) {
  const RewardConfig c;
  const auto r_i = [&](uint32_t before, uint32_t after) {
    return compute_reward(stats(before, 100), stats(after, 100), std::nullopt, c).iou_term;
  };
  EXPECT_NEAR(r_i(20, 30), 0.1, 1e-15);  // 0.3 - 0.2
  EXPECT_NEAR(r_i(30, 20), -0.1, 1e-15);
  EXPECT_NEAR(r_i(40, 50), 0.05 - 0.4, 1e-15);  // crossing X_thr upwards, as printed
  EXPECT_NEAR(r_i(80, 90), (3.8 * 0.81 - 1.8 * 0.9) - (3.8 * 0.64 - 1.8 * 0.8), 1e-12);  // 0.466
  EXPECT_NEAR(r_i(90, 100), 2.0 - 1.458, 1e-12);
  EXPECT_EQ(r_i(70, 70), 0.0);
}

TEST(Reward, CentreReward) {
  const glm::dvec2 target(50, 60);
  EXPECT_NEAR(centre_reward(glm::dvec2(54, 60), target), 0.5, 1e-15);              // 4^(-1/2)
  EXPECT_NEAR(centre_reward(glm::dvec2(50, 60 + 16), target), 0.25, 1e-15);        // 16^(-1/2)
  EXPECT_NEAR(centre_reward(glm::dvec2(50 + 2.4, 60 + 3.2), target), 0.5, 1e-15);  // d = 4
  EXPECT_EQ(centre_reward(glm::dvec2(50.25, 60), target), 1.0);   // 0.25^(-1/2) = 2, capped
  EXPECT_EQ(centre_reward(glm::dvec2(50, 60.64), target), 1.0);   // 0.64^(-1/2) = 1.25, capped
  EXPECT_EQ(centre_reward(glm::dvec2(51, 60), target), 1.0);      // d = 1: both branches 1
  EXPECT_EQ(centre_reward(target, target), 1.0);                  // d = 0, no division by zero
  EXPECT_EQ(centre_reward(std::nullopt, target), 0.0);            // empty rendered mask
  EXPECT_EQ(centre_reward(glm::dvec2(1, 1), std::nullopt), 0.0);  // empty target mask

  // compute_reward takes the rendered centroid from the mask after the step.
  const RewardConfig c;
  EXPECT_NEAR(
      compute_reward(stats(0, 10, glm::dvec2(0, 0)), stats(0, 10, glm::dvec2(54, 60)), target, c)
          .centre_term,
      0.5, 1e-15);
  EXPECT_EQ(compute_reward(stats(0, 10, glm::dvec2(50, 60)), stats(0, 10), target, c).centre_term,
            0.0);
}

TEST(Reward, GoalIsIouAfterTheStepAtLeastThreshold) {
  const RewardConfig c;
  const RewardTerms at = compute_reward(stats(0, 100), stats(98, 100), std::nullopt, c);
  EXPECT_TRUE(at.goal);  // exactly 0.98: >=
  EXPECT_EQ(at.goal_term, 1.0);
  const RewardTerms below = compute_reward(stats(0, 100), stats(9799, 10000), std::nullopt, c);
  EXPECT_FALSE(below.goal);
  EXPECT_EQ(below.goal_term, 0.0);
  // Only the IoU after the step counts: leaving the goal is not a goal.
  EXPECT_FALSE(compute_reward(stats(99, 100), stats(97, 100), std::nullopt, c).goal);
}

TEST(Reward, TotalIsTheWeightedSum) {
  // IoU 0.9 -> 0.98, rendered centroid 4 px from the target's:
  // r_I = 1.88552 - (3.8 * 0.81 - 1.8 * 0.9) = 1.88552 - 1.458 = 0.42752; r_C = 0.5; r_G = 1;
  // total = 0.42752 + 1 * 0.5 + 2 * 1 = 2.92752.
  const RewardConfig c;
  const RewardTerms r = compute_reward(stats(90, 100, glm::dvec2(0, 0)),
                                       stats(98, 100, glm::dvec2(10, 4)), glm::dvec2(10, 0), c);
  EXPECT_NEAR(r.iou_term, 0.42752, 1e-12);
  EXPECT_NEAR(r.centre_term, 0.5, 1e-15);
  EXPECT_EQ(r.goal_term, 1.0);
  EXPECT_TRUE(r.goal);
  EXPECT_NEAR(r.total, 2.92752, 1e-12);

  RewardConfig weighted = c;
  weighted.sigma_c = 0.5;
  weighted.sigma_g = 3.0;
  const RewardTerms w =
      compute_reward(stats(90, 100, glm::dvec2(0, 0)), stats(98, 100, glm::dvec2(10, 4)),
                     glm::dvec2(10, 0), weighted);
  EXPECT_NEAR(w.total, 0.42752 + 0.5 * 0.5 + 3.0 * 1.0, 1e-12);
}

TEST(Reward, ContinuousVariantIsContinuousAtThreshold) {
  RewardConfig c;
  c.continuous_f = true;
  const double below = iou_shaping(std::nextafter(0.5, 0.0), c);
  EXPECT_NEAR(iou_shaping(0.5, c), 0.5, 1e-15);
  EXPECT_NEAR(iou_shaping(0.5, c) - below, 0.0, 1e-15);
  EXPECT_NEAR(iou_shaping(1.0, c), 2.45, 1e-15);  // 3.8 - 1.8 + 0.45
  EXPECT_DOUBLE_EQ(iou_shaping(0.3, c), 0.3);     // lower branch unchanged
  // Same slope as the printed f above X_thr: only an offset.
  RewardConfig printed;
  EXPECT_NEAR(iou_shaping(0.9, c) - iou_shaping(0.7, c),
              iou_shaping(0.9, printed) - iou_shaping(0.7, printed), 1e-12);
  // Crossing X_thr upwards is now rewarded: r_I(0.4 -> 0.5) = 0.1.
  EXPECT_NEAR(compute_reward(stats(40, 100), stats(50, 100), std::nullopt, c).iou_term, 0.1, 1e-15);
}

TEST(Reward, CentreDifferencePaysTheChangeAndTelescopes) {
  RewardConfig c;
  c.centre_difference = true;
  const glm::dvec2 target(50, 60);
  // 16 px -> 4 px from the target: 0.5 - 0.25; and back: the negative.
  const MaskStats far = stats(0, 10, glm::dvec2(50, 76)), near = stats(0, 10, glm::dvec2(54, 60));
  EXPECT_NEAR(compute_reward(far, near, target, c).centre_term, 0.25, 1e-15);
  EXPECT_NEAR(compute_reward(near, far, target, c).centre_term, -0.25, 1e-15);
  // From an empty render (no centroid, r_C = 0) to the centre: the full 1.
  EXPECT_EQ(compute_reward(stats(0, 10), stats(0, 10, target), target, c).centre_term, 1.0);
  // Over an episode the terms sum to r_C(last) - r_C(first), whatever the path.
  const MaskStats path[] = {far, near, stats(0, 10, glm::dvec2(50, 61)), far, stats(0, 10, target)};
  double sum = 0;
  for (size_t k = 1; k < std::size(path); ++k) sum += compute_reward(path[k - 1], path[k], target, c).centre_term;
  EXPECT_NEAR(sum, 1.0 - 0.25, 1e-15);
}

}  // namespace
}  // namespace posefree
