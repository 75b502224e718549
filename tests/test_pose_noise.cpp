// The paper's initial-pose noise (envs/pose_noise.h): its statistics, its bounds, and seeding.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "envs/pose_noise.h"

namespace posefree {
namespace {

TEST(PoseNoise, AnglesAreBoundedGaussiansOfTheConfiguredSd) {
  std::mt19937_64 rng(1);
  const InitNoiseConfig config;
  const int n = 20000;
  glm::dvec3 sum(0), sum_sq(0);
  for (int i = 0; i < n; ++i) {
    const glm::dvec3 a = sample_rotation_noise_deg(rng, config);
    for (int k = 0; k < 3; ++k) ASSERT_LE(std::abs(a[k]), 45.0);
    sum += a;
    sum_sq += a * a;
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(sum[k] / n, 0.0, 0.4);
    // Redrawing beyond 3 sd trims the tails: the sd stays within a few percent of 15.
    EXPECT_NEAR(std::sqrt(sum_sq[k] / n), 15.0, 0.6);
  }
}

TEST(PoseNoise, TranslationOffsetsHaveThePapersSd) {
  std::mt19937_64 rng(2);
  Pose gt;
  gt.t = {50, -30, 900};
  const int n = 20000;
  glm::dvec3 sum(0), sum_sq(0);
  for (int i = 0; i < n; ++i) {
    const glm::dvec3 d = perturb_pose(gt, {}, rng).t - gt.t;
    sum += d;
    sum_sq += d * d;
  }
  const glm::dvec3 sd = glm::sqrt(sum_sq / double(n));
  EXPECT_NEAR(sd.x, 20.0, 0.6);
  EXPECT_NEAR(sd.y, 20.0, 0.6);
  EXPECT_NEAR(sd.z, 50.0, 1.5);
  EXPECT_NEAR(glm::length(sum / double(n)), 0.0, 1.5);
}

TEST(PoseNoise, RotationIsAboutCameraAxesAndKeepsARotation) {
  // 90 degrees about camera z maps camera x to camera y.
  const glm::dmat3 R = rotation_from_angles_deg({0, 0, 90});
  const glm::dvec3 y = R * glm::dvec3(1, 0, 0);
  EXPECT_NEAR(y.x, 0, 1e-12);
  EXPECT_NEAR(y.y, 1, 1e-12);
  std::mt19937_64 rng(3);
  Pose gt;
  gt.t = {0, 0, 1000};
  const Pose noisy = perturb_pose(gt, {}, rng);
  EXPECT_TRUE(is_valid_pose(noisy, 1e-9));
}

TEST(PoseNoise, SameSeedSamePoses) {
  std::mt19937_64 a(7), b(7), c(8);
  Pose gt;
  gt.t = {0, 0, 1000};
  const Pose pa = perturb_pose(gt, {}, a), pb = perturb_pose(gt, {}, b), pc = perturb_pose(gt, {}, c);
  EXPECT_EQ(pa.t, pb.t);
  EXPECT_EQ(pa.R, pb.R);
  EXPECT_NE(pa.t, pc.t);
}

TEST(PoseNoise, BadConfigIsRejected) {
  std::mt19937_64 rng(4);
  EXPECT_THROW(sample_rotation_noise_deg(rng, {.rotation_sd_deg = -1}), std::invalid_argument);
  EXPECT_THROW(sample_rotation_noise_deg(rng, {.rotation_sd_deg = 15, .rotation_max_deg = 1}),
               std::invalid_argument);
}

}  // namespace
}  // namespace posefree
