// Pose and camera conventions (engine/geometry.h): BOP conversions, pose validity, projection
// and the crop-window intrinsics the renderer draws zoomed crops with.
#include "engine/geometry.h"
#include "engine/views.h"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>
#include <limits>
#include <random>

namespace posefree {
namespace {

TEST(Geometry, PoseFromBopReadsRowMajorRotation) {
  // BOP's cam_R_m2c is row-major: p_cam = R * p_obj + t with R = [[1 2 3] [4 5 6] [7 8 9]].
  const Pose pose = pose_from_bop({1, 2, 3, 4, 5, 6, 7, 8, 9}, {10, 20, 30});
  const glm::dvec3 p = pose.R * glm::dvec3(1, 0, 0) + pose.t;  // first column plus t
  EXPECT_EQ(p, glm::dvec3(1 + 10, 4 + 20, 7 + 30));
  EXPECT_EQ(pose.R * glm::dvec3(0, 0, 1), glm::dvec3(3, 6, 9));
  EXPECT_EQ(pose.t, glm::dvec3(10, 20, 30));
}

TEST(Geometry, BopRotationRoundTripIsExact) {
  std::mt19937 rng(4);
  for (int i = 0; i < 20; ++i) {
    const glm::dmat3 R = random_rotation(rng);
    const std::array<double, 9> bop = rotation_to_bop(R);
    const Pose pose = pose_from_bop(bop, {1, 2, 3});
    EXPECT_EQ(pose.R, R);
    EXPECT_EQ(rotation_to_bop(pose.R), bop);
  }
}

TEST(Geometry, ValidPoseAcceptsRotationsOnly) {
  std::mt19937 rng(5);
  Pose pose;
  EXPECT_TRUE(is_valid_pose(pose));
  pose.R = random_rotation(rng);
  pose.t = {10, -20, 700};
  EXPECT_TRUE(is_valid_pose(pose));

  Pose nan_r = pose;
  nan_r.R[1][2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(is_valid_pose(nan_r));
  Pose nan_t = pose;
  nan_t.t.y = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(is_valid_pose(nan_t));
  Pose inf_t = pose;
  inf_t.t.z = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(is_valid_pose(inf_t));

  Pose scaled = pose;
  scaled.R = pose.R * 1.1;  // orthogonal but not orthonormal
  EXPECT_FALSE(is_valid_pose(scaled));
  Pose reflected = pose;
  reflected.R[0] = -reflected.R[0];  // orthonormal, det -1
  EXPECT_FALSE(is_valid_pose(reflected));
  Pose sheared;
  sheared.R[1][0] = 0.1;
  EXPECT_FALSE(is_valid_pose(sheared));

  // Within tolerance: a rotation perturbed by 1e-5 passes the default but not a 1e-7 check.
  Pose nearly = pose;
  nearly.R[0][0] += 1e-5;
  EXPECT_TRUE(is_valid_pose(nearly));
  EXPECT_FALSE(is_valid_pose(nearly, 1e-7));
}

TEST(Geometry, NearestRotationRepairsNearlyOrthonormalData) {
  std::mt19937 rng(8);
  const glm::dmat3 R = random_rotation(rng);
  EXPECT_LT(glm::length(glm::dvec3(nearest_rotation(R)[1] - R[1])), 1e-14);  // a rotation stays
  // Off by 0.014, as LM-O's worst ground truth: the result is a rotation to rounding, and close.
  glm::dmat3 off = R;
  off[0][0] += 0.014;
  off[2][1] -= 0.01;
  const glm::dmat3 fixed = nearest_rotation(off);
  EXPECT_FALSE(is_valid_pose({off, {0, 0, 500}}, 1e-3));
  EXPECT_TRUE(is_valid_pose({fixed, {0, 0, 500}}, 1e-12));
  for (int c = 0; c < 3; ++c) EXPECT_LT(glm::length(fixed[c] - off[c]), 0.02);
}

TEST(Geometry, IntrinsicsFromKAndProjection) {
  const Intrinsics K = intrinsics_from_K({572.4114, 0, 325.2611, 0, 573.57043, 242.04899, 0, 0, 1});
  EXPECT_EQ(K.fx, 572.4114);
  EXPECT_EQ(K.fy, 573.57043);
  EXPECT_EQ(K.cx, 325.2611);
  EXPECT_EQ(K.cy, 242.04899);
  const glm::dvec2 uv = project({500, 500, 100, 100}, {10, -20, 200});
  EXPECT_DOUBLE_EQ(uv.x, 100 + 500 * 10 / 200.0);
  EXPECT_DOUBLE_EQ(uv.y, 100 - 500 * 20 / 200.0);
  // The principal point is where the optical axis lands.
  EXPECT_EQ(project(K, {0, 0, 750}), glm::dvec2(K.cx, K.cy));
}

// Window mapping: x_edge' = (x_edge - w.x) * out_w / w.width with x_edge = u + 0.5.
TEST(Geometry, CropIntrinsicsMatchTheWindowMapping) {
  const Intrinsics K{572.4114, 573.57043, 325.2611, 242.04899};
  const Window windows[] = {{100, 50, 256, 256}, {-20.25, 300.5, 96, 48}, {0, 0, 640, 480}};
  const int outs[][2] = {{128, 128}, {64, 64}, {320, 200}};
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> xy(-150, 150), z(300, 1500);
  for (const Window& w : windows) {
    for (const auto& out : outs) {
      const Intrinsics Kc = crop_intrinsics(K, w, out[0], out[1]);
      for (int k = 0; k < 10; ++k) {
        const glm::dvec3 p{xy(rng), xy(rng), z(rng)};
        const glm::dvec2 full = project(K, p), crop = project(Kc, p);
        EXPECT_NEAR(crop.x + 0.5, (full.x + 0.5 - w.x) * out[0] / w.width, 1e-9);
        EXPECT_NEAR(crop.y + 0.5, (full.y + 0.5 - w.y) * out[1] / w.height, 1e-9);
      }
    }
  }
}

TEST(Geometry, CropWindowCornersMapToRasterCorners) {
  const Intrinsics K{600, 600, 320, 240};
  const Window w{200, 100, 80, 40};
  const Intrinsics Kc = crop_intrinsics(K, w, 160, 80);
  // A camera point on the ray through the window's top-left corner (edge coordinates), i.e.
  // OpenCV (u, v) = (w.x - 0.5, w.y - 0.5), lands on edge coordinate (0, 0) of the crop.
  const double Z = 1000;
  const glm::dvec3 top_left{(w.x - 0.5 - K.cx) * Z / K.fx, (w.y - 0.5 - K.cy) * Z / K.fy, Z};
  const glm::dvec2 c0 = project(Kc, top_left);
  EXPECT_NEAR(c0.x + 0.5, 0.0, 1e-9);
  EXPECT_NEAR(c0.y + 0.5, 0.0, 1e-9);
  const glm::dvec3 bottom_right{(w.x + w.width - 0.5 - K.cx) * Z / K.fx,
                                (w.y + w.height - 0.5 - K.cy) * Z / K.fy, Z};
  const glm::dvec2 c1 = project(Kc, bottom_right);
  EXPECT_NEAR(c1.x + 0.5, 160.0, 1e-9);
  EXPECT_NEAR(c1.y + 0.5, 80.0, 1e-9);
}

TEST(Geometry, FullImageWindowKeepsIntrinsics) {
  const Intrinsics K{572.4114, 573.57043, 325.2611, 242.04899};
  const Intrinsics Kc = crop_intrinsics(K, {0, 0, 640, 480}, 640, 480);
  EXPECT_EQ(Kc.fx, K.fx);
  EXPECT_EQ(Kc.fy, K.fy);
  EXPECT_EQ(Kc.cx, K.cx);
  EXPECT_EQ(Kc.cy, K.cy);
  // Half resolution of the full image: focal lengths halve, edge coordinates halve.
  const Intrinsics half = crop_intrinsics(K, {0, 0, 640, 480}, 320, 240);
  EXPECT_DOUBLE_EQ(half.fx, K.fx / 2);
  EXPECT_DOUBLE_EQ(half.cx + 0.5, (K.cx + 0.5) / 2);
}

}  // namespace
}  // namespace posefree
