// Pose metrics and their aggregation against hand-computed cases.
#include <gtest/gtest.h>

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include "envs/evaluation.h"
#include "envs/pose_noise.h"
#include "tests/lmo_data.h"

namespace posefree {
namespace {

glm::dmat3 rot_z(double deg) { return rotation_from_angles_deg({0, 0, deg}); }

TEST(PoseMetrics, AddIsTheMeanPointDistance) {
  const std::vector<glm::dvec3> points{{1, 0, 0}, {0, 1, 0}};
  const Pose truth{glm::dmat3(1.0), {0, 0, 100}};
  const Pose estimate{glm::dmat3(1.0), {3, 4, 100}};
  EXPECT_DOUBLE_EQ(add_error(points, estimate, truth), 5.0);
  EXPECT_DOUBLE_EQ(translation_error_mm(estimate.t, truth.t), 5.0);
  EXPECT_DOUBLE_EQ(rotation_error_deg(estimate.R, truth.R), 0.0);
}

TEST(PoseMetrics, AddsIgnoresASymmetryThatAddCounts) {
  // A square symmetric under 90 degrees about z, estimated 90 degrees off.
  const ModelPoints square({{10, 0, 0}, {0, 10, 0}, {-10, 0, 0}, {0, -10, 0}});
  const Pose truth{glm::dmat3(1.0), {0, 0, 500}};
  const Pose estimate{rot_z(90), {0, 0, 500}};
  EXPECT_NEAR(add_error(square.points(), estimate, truth), 10 * std::sqrt(2.0), 1e-9);  // 14.142
  EXPECT_NEAR(square.adds_error(estimate, truth), 0.0, 1e-9);
  EXPECT_NEAR(rotation_error_deg(estimate.R, truth.R), 90.0, 1e-9);
  // Off by 45 degrees: every truth point is 2 * 10 * sin(22.5 deg) = 7.654 from its nearest.
  const Pose half{rot_z(45), {0, 0, 500}};
  EXPECT_NEAR(square.adds_error(half, truth), 20 * std::sin(M_PI / 8), 1e-9);
  EXPECT_NEAR(add_error(square.points(), half, truth), 20 * std::sin(M_PI / 8), 1e-9);
}

TEST(PoseMetrics, Proj2dIsTheMeanPixelDistance) {
  const std::vector<glm::dvec3> points{{0, 0, 0}, {0, 0, 0}};
  const Intrinsics K{512, 512, 320, 240};
  const Pose truth{glm::dmat3(1.0), {0, 0, 1024}};
  const Pose estimate{glm::dmat3(1.0), {10, 0, 1024}};  // 512 * 10 / 1024 = 5 px exactly
  EXPECT_DOUBLE_EQ(proj2d_error(points, estimate, truth, K), 5.0);
}

TEST(PoseMetrics, ViewpointAnglesSeparateAzimuthElevationAndInPlane) {
  const Pose base{rotation_from_angles_deg({-60, 10, 5}), {0, 0, 800}};
  const Viewpoint v0 = viewpoint(base);
  // Turning the camera about its line of sight changes only the in-plane angle.
  const Viewpoint v1 = viewpoint({rot_z(30) * base.R, base.t});
  EXPECT_NEAR(v1.azimuth, v0.azimuth, 1e-9);
  EXPECT_NEAR(v1.elevation, v0.elevation, 1e-9);
  EXPECT_NEAR(std::remainder(v1.in_plane - v0.in_plane, 360.0), 30.0, 1e-9);
  // Turning the object about its own z axis by 20 degrees moves the camera's azimuth by -20.
  const Viewpoint v2 = viewpoint({base.R * rot_z(20), base.t});
  EXPECT_NEAR(std::remainder(v2.azimuth - v0.azimuth, 360.0), -20.0, 1e-9);
  EXPECT_NEAR(v2.elevation, v0.elevation, 1e-9);
  const ModelPoints one({{0, 0, 0}});
  const PoseErrors e = pose_errors(one, {rot_z(30) * base.R, base.t + glm::dvec3(0, 0, 15)}, base,
                                   {500, 500, 320, 240});
  EXPECT_NEAR(e.angles_deg.in_plane, 30.0, 1e-9);
  EXPECT_NEAR(e.angles_deg.azimuth, 0.0, 1e-9);
  EXPECT_DOUBLE_EQ(e.axis_mm.z, 15.0);
  EXPECT_DOUBLE_EQ(e.axis_mm.x, 0.0);
}

EstimateErrors errors_of(double add, double proj2d, double diameter = 100) {
  static const BopAnnotation annotation{.obj_id = 1};
  EstimateErrors e{.annotation = &annotation, .add_or_adds_mm = add, .diameter_mm = diameter};
  e.errors.proj2d_px = proj2d;
  return e;
}

TEST(Evaluation, ExactlyAtAThresholdIsNotCorrect) {
  const EvalConfig config;
  // 0.1 d of a 100 mm object is 10 mm; BOP counts e < theta.
  EXPECT_EQ(summarize(std::vector{errors_of(10.0, 5.0)}, config).add[2], 0.0);
  EXPECT_EQ(summarize(std::vector{errors_of(9.999, 4.999)}, config).add[2], 100.0);
  const Accuracy a = summarize(std::vector{errors_of(10.0, 5.0)}, config);
  EXPECT_EQ(a.proj2d[1], 0.0);   // 5 px is not < 5 px
  EXPECT_EQ(a.proj2d[2], 100.0);  // but is < 10 px
  EXPECT_EQ(a.add[1], 0.0);
}

TEST(Evaluation, AccuraciesArePercentOfEstimatesPerObject) {
  const EvalConfig config;
  std::vector<EstimateErrors> list{errors_of(1, 1), errors_of(4, 3), errors_of(8, 6), errors_of(30, 20)};
  static const BopAnnotation other{.obj_id = 5};
  list[3].annotation = &other;
  const AccuracyReport r = report(list, config);
  ASSERT_EQ(r.objects.size(), 2u);
  const Accuracy& a = r.objects.at(1);
  EXPECT_EQ(a.n, 3);
  EXPECT_DOUBLE_EQ(a.add[0], 100.0 / 3);  // 1 < 2 mm
  EXPECT_DOUBLE_EQ(a.add[1], 200.0 / 3);  // 1, 4 < 5 mm
  EXPECT_DOUBLE_EQ(a.add[2], 100.0);
  EXPECT_DOUBLE_EQ(a.proj2d[0], 100.0 / 3);
  EXPECT_DOUBLE_EQ(a.proj2d[1], 200.0 / 3);
  EXPECT_EQ(r.objects.at(5).add[2], 0.0);
  EXPECT_EQ(r.all.n, 4);
  EXPECT_DOUBLE_EQ(r.all.add[2], 75.0);
  const nlohmann::json j = to_json(r);
  EXPECT_EQ(j["all"]["n"], 4);
  EXPECT_DOUBLE_EQ(j["all"]["add_0.1d"].get<double>(), 75.0);
  EXPECT_DOUBLE_EQ(j["objects"]["1"]["proj2d_5px"].get<double>(), 200.0 / 3);
}

TEST(Evaluation, SymmetricObjectsUseAdds) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset lmo = BopDataset::open({.root = POSEFREE_LMO_DIR, .objects = {11}, .min_visib_fract = 0.8});
  const auto anns = lmo.annotations();
  ASSERT_FALSE(anns.empty());
  // The glue turned half a turn about its long axis: ADD sees it, ADD-S much less.
  EpisodeStart turned{anns[0], anns[0]->pose};
  turned.initial.R = anns[0]->pose.R * rotation_from_angles_deg({0, 0, 180});
  EpisodeStart exact{anns[0], anns[0]->pose};
  const auto plain = evaluate_estimates(lmo, std::vector{turned, exact}, EvalConfig{});
  const auto sym = evaluate_estimates(lmo, std::vector{turned, exact}, EvalConfig{.symmetric = {11}});
  EXPECT_DOUBLE_EQ(plain[0].add_or_adds_mm, plain[0].errors.add_mm);
  EXPECT_DOUBLE_EQ(sym[0].add_or_adds_mm, sym[0].errors.adds_mm);
  EXPECT_LT(sym[0].errors.adds_mm, 0.5 * sym[0].errors.add_mm);
  EXPECT_NEAR(plain[1].errors.add_mm, 0.0, 1e-9);
  EXPECT_NEAR(plain[1].errors.proj2d_px, 0.0, 1e-9);
  EXPECT_EQ(summarize(std::vector{plain[1]}, EvalConfig{}).add[0], 100.0);
}

}  // namespace
}  // namespace posefree
