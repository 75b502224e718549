// Pose metrics and their aggregation against hand-computed cases.
#include <gtest/gtest.h>

#include <cmath>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/quaternion.hpp>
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

// A missed detection as some methods write it (identity rotation, t = 0) is a wrong estimate,
// not an error: every error is large or not finite, and no threshold passes it.
TEST(PoseMetrics, AnEstimateAtTheCameraIsWrongNotAnError) {
  const ModelPoints pair({{-10, 0, 0}, {10, 0, 0}});
  const Pose truth{glm::dmat3(1.0), {0, 0, 1000}};
  PoseErrors e;
  ASSERT_NO_THROW(e = pose_errors(pair, {glm::dmat3(1.0), glm::dvec3(0.0)}, truth, {500, 500, 320, 240}));
  EXPECT_DOUBLE_EQ(e.add_mm, 1000.0);
  EXPECT_DOUBLE_EQ(e.mssd_mm, 1000.0);
  EXPECT_FALSE(e.proj2d_px < 1e6);  // the points sit in the camera's centre: infinite or NaN
  EXPECT_DOUBLE_EQ(e.angles_deg.azimuth, 180.0);
  EXPECT_DOUBLE_EQ(e.angles_deg.in_plane, 180.0);
}

TEST(PoseMetrics, MssdAndMspdOfAPoseWrongOnlyInDepth) {
  // Two points 20 mm apart across the optical axis, 1000 mm away; the estimate 100 mm farther.
  const ModelPoints pair({{-10, 0, 0}, {10, 0, 0}});
  const Intrinsics K{500, 500, 320, 240};
  const Pose truth{glm::dmat3(1.0), {0, 0, 1000}};
  const Pose estimate{glm::dmat3(1.0), {0, 0, 1100}};
  EXPECT_NEAR(pair.mssd_error(estimate, truth), 100.0, 1e-9);
  // Each point projects 500 * 10 / 1000 = 5 px from the centre under the truth and 500 * 10 /
  // 1100 = 4.545 px under the estimate: 0.4545 px apart, the most and the mean alike.
  EXPECT_NEAR(pair.mspd_error(estimate, truth, K), 5.0 - 5000.0 / 1100, 1e-9);
  EXPECT_NEAR(proj2d_error(pair.points(), estimate, truth, K), 5.0 - 5000.0 / 1100, 1e-9);
}

TEST(PoseMetrics, MssdForgivesADiscreteSymmetryAndIsTheLargestDistance) {
  // A square, symmetric under quarter turns about z (models_info's "symmetries_discrete" lists
  // the three that are not the identity).
  BopObjectInfo square_info;
  for (double deg : {90.0, 180.0, 270.0})
    square_info.symmetries_discrete.push_back({rot_z(deg), {0, 0, 0}});
  const std::vector<Pose> syms = symmetry_transformations(square_info);
  ASSERT_EQ(syms.size(), 4u);  // the identity first
  EXPECT_EQ(syms[0].R, glm::dmat3(1.0));
  const ModelPoints square({{10, 0, 0}, {0, 10, 0}, {-10, 0, 0}, {0, -10, 0}}, syms);
  const ModelPoints asymmetric({{10, 0, 0}, {0, 10, 0}, {-10, 0, 0}, {0, -10, 0}});
  const Intrinsics K{500, 500, 320, 240};
  const Pose truth{glm::dmat3(1.0), {0, 0, 500}};
  const Pose quarter{rot_z(90), {0, 0, 500}};
  EXPECT_NEAR(square.mssd_error(quarter, truth), 0.0, 1e-9);
  EXPECT_NEAR(square.mspd_error(quarter, truth, K), 0.0, 1e-9);
  EXPECT_NEAR(asymmetric.mssd_error(quarter, truth), 10 * std::sqrt(2.0), 1e-9);
  // 45 degrees off: every point moves along a chord of 2 * 10 * sin(22.5 deg) to either
  // neighbouring symmetric pose; 500 / 500 px per mm at that depth.
  const Pose eighth{rot_z(45), {0, 0, 500}};
  EXPECT_NEAR(square.mssd_error(eighth, truth), 20 * std::sin(M_PI / 8), 1e-9);
  EXPECT_NEAR(square.mspd_error(eighth, truth, K), 20 * std::sin(M_PI / 8), 1e-9);
  // One point of four moves (a quarter turn about y): MSSD is its distance, ADD the mean.
  const ModelPoints tall({{0, 0, 0}, {0, 0, 0}, {0, 0, 0}, {30, 0, 0}});
  const Pose tilted{rotation_from_angles_deg({0, 90, 0}), {0, 0, 500}};
  EXPECT_NEAR(tall.mssd_error(tilted, truth), 30 * std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(add_error(tall.points(), tilted, truth), 30 * std::sqrt(2.0) / 4, 1e-9);
}

TEST(PoseMetrics, ContinuousSymmetriesAreDiscretisedAsBopDoes) {
  // A ring of radius 10 about an axis parallel to y through (5, 0, 0).
  BopObjectInfo ring_info;
  ring_info.symmetries_continuous.push_back({{0, 1, 0}, {5, 0, 0}});
  const std::vector<Pose> syms = symmetry_transformations(ring_info);
  ASSERT_EQ(syms.size(), 315u);  // ceil(pi / 0.01)
  for (const Pose& s : syms)     // every one keeps the axis where it is
    EXPECT_LT(glm::distance(s.R * glm::dvec3(5, 7, 0) + s.t, glm::dvec3(5, 7, 0)), 1e-9);
  std::vector<glm::dvec3> ring;
  for (int i = 0; i < 36; ++i)
    ring.push_back(glm::dvec3(5, 0, 0) +
                   10.0 * glm::dvec3(std::cos(i * M_PI / 18), 0, std::sin(i * M_PI / 18)));
  const ModelPoints symmetric(ring, syms), plain(ring);
  // Turned 37 degrees about the axis: the nearest discrete step is at most half a step of
  // 2 pi / 315 away, which moves a point 10 mm from the axis by at most 10 * pi / 315 = 0.0997 mm.
  const glm::dmat3 R = glm::mat3_cast(glm::angleAxis(37 * M_PI / 180, glm::dvec3(0, 1, 0)));
  const Pose truth{glm::dmat3(1.0), {0, 0, 800}};
  const Pose turned{R, truth.t + glm::dvec3(5, 0, 0) - R * glm::dvec3(5, 0, 0)};
  EXPECT_LT(symmetric.mssd_error(turned, truth), 10 * M_PI / 315);
  EXPECT_NEAR(plain.mssd_error(turned, truth), 20 * std::sin(37 * M_PI / 360), 1e-9);
  // Discrete and continuous symmetries combine: every pair.
  ring_info.symmetries_discrete.push_back({rotation_from_angles_deg({180, 0, 0}), {0, 0, 0}});
  EXPECT_EQ(symmetry_transformations(ring_info).size(), 630u);
}

EstimateErrors errors_of(double add, double proj2d, double diameter = 100) {
  static const BopAnnotation annotation{.obj_id = 1};
  EstimateErrors e{
      .annotation = &annotation, .add_or_adds_mm = add, .diameter_mm = diameter, .image_width = 640};
  e.errors.proj2d_px = proj2d;
  return e;
}

TEST(Evaluation, Bop19AverageRecallsOverTenThresholds) {
  const EvalConfig config;
  EstimateErrors a = errors_of(0, 0), b = errors_of(0, 0);
  a.errors.mssd_mm = 12;       // below 0.15, ..., 0.50 of 100 mm: 8 of 10
  a.errors.mspd_px = 7;        // at 1280 px wide: 3.5 px at 640, below all ten (5, ..., 50)
  a.image_width = 1280;
  b.errors.mssd_mm = 60;       // above 0.50 d: none
  b.errors.mspd_px = 7;        // at 320 px wide: 14 px at 640, below 15, ..., 50: 8 of 10
  b.image_width = 320;
  const Accuracy one = summarize(std::vector{a}, config);
  EXPECT_DOUBLE_EQ(one.ar_mssd, 0.8);
  EXPECT_DOUBLE_EQ(one.ar_mspd, 1.0);
  EXPECT_DOUBLE_EQ(one.ar, 0.9);
  const Accuracy two = summarize(std::vector{a, b}, config);
  EXPECT_DOUBLE_EQ(two.ar_mssd, 0.4);
  EXPECT_DOUBLE_EQ(two.ar_mspd, 0.9);
  EXPECT_DOUBLE_EQ(two.ar, 0.65);
  const nlohmann::json j = to_json(two);
  EXPECT_DOUBLE_EQ(j["ar_mssd"].get<double>(), 0.4);
  EXPECT_TRUE(j["ar_vsd"].is_null());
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
  const BopDataset lmo = BopDataset::open({.root = testing::lmo_dir(), .objects = {11}, .min_visib_fract = 0.8});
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

TEST(Evaluation, TheGluesListedSymmetryCostsNothingInMssd) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const BopDataset lmo = BopDataset::open({.root = testing::lmo_dir(), .objects = {11}, .min_visib_fract = 0.8});
  const BopObjectInfo& glue = lmo.objects().at(11);
  ASSERT_EQ(glue.symmetries_discrete.size(), 1u);  // models_info.json: one discrete symmetry
  const BopAnnotation& a = *lmo.annotations()[0];
  // The ground truth composed with that symmetry: the same shape, a different pose.
  const Pose& s = glue.symmetries_discrete[0];
  EpisodeStart flipped{&a, {a.pose.R * s.R, a.pose.R * s.t + a.pose.t}};
  const auto errors = evaluate_estimates(lmo, std::vector{flipped}, EvalConfig{});
  EXPECT_GT(errors[0].errors.add_mm, 0.1 * glue.diameter_mm);  // ADD calls it wrong
  EXPECT_NEAR(errors[0].errors.mssd_mm, 0.0, 1e-6);
  EXPECT_NEAR(errors[0].errors.mspd_px, 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(summarize(errors, EvalConfig{}).ar, 1.0);
}

}  // namespace
}  // namespace posefree
