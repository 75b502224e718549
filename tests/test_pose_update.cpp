// DeepIM's disentangled pose update and the PFRL actions (envs/pose_update.h): the update's
// formulas and inverse, the 26 discrete actions as the header's table documents them, their
// inverses, continuous actions and rejected input.
#include "envs/pose_update.h"

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

namespace posefree {
namespace {

constexpr double kFx = 572.4114, kFy = 573.57043;  // LINEMOD's camera
constexpr Intrinsics kK{kFx, kFy, 325.2611, 242.04899};
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

glm::dmat3 random_rotation(std::mt19937& rng) {
  std::uniform_real_distribution<double> angle(-3.14, 3.14);
  glm::dmat4 m(1.0);
  m = glm::rotate(m, angle(rng), {0, 0, 1});
  m = glm::rotate(m, angle(rng), {0, 1, 0});
  m = glm::rotate(m, angle(rng), {1, 0, 0});
  return glm::dmat3(m);
}

Pose random_pose(std::mt19937& rng) {
  std::uniform_real_distribution<double> xy(-200, 200), z(300, 2000);
  return {random_rotation(rng), {xy(rng), xy(rng), z(rng)}};
}

void expect_near(const glm::dmat3& a, const glm::dmat3& b, double tol) {
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r)
      EXPECT_NEAR(a[c][r], b[c][r], tol) << "entry [" << c << "][" << r << "]";
}

void expect_near(const glm::dvec3& a, const glm::dvec3& b, double tol) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], tol) << "component " << i;
}

void expect_pose_near(const Pose& a, const Pose& b, double tol) {
  expect_near(a.R, b.R, tol);
  expect_near(a.t, b.t, tol);
}

// Expects `f` to throw std::invalid_argument whose message contains `needle`.
void expect_invalid(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one mentioning '" << needle << "'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

double rotation_angle(const glm::dmat3& R) {
  const double c = (R[0][0] + R[1][1] + R[2][2] - 1.0) / 2.0;
  return std::acos(std::clamp(c, -1.0, 1.0));
}

TEST(PoseUpdate, HandComputedDeepImCase) {
  // t = (10, 20, 1000), v = (0.01, 0, ln 2): z = 1000 / 2 = 500,
  // x = 500 (0.01 + 10/1000) = 10, y = 500 (0 + 20/1000) = 10.
  const Pose pose{glm::dmat3(1.0), {10, 20, 1000}};
  const Pose out = apply_delta(pose, {glm::dmat3(1.0), {0.01, 0.0, std::log(2.0)}});
  expect_near(out.t, {10, 10, 500}, 1e-12);
  EXPECT_EQ(out.R, glm::dmat3(1.0));

  const PoseDelta back = delta_between(pose, out);
  expect_near(back.v, {0.01, 0.0, std::log(2.0)}, 1e-15);
}

TEST(PoseUpdate, RotationIsAboutTheObjectOriginAndLeavesTranslation) {
  std::mt19937 rng(1);
  for (int i = 0; i < 20; ++i) {
    const Pose pose = random_pose(rng);
    const glm::dmat3 R_delta = random_rotation(rng);
    const Pose out = apply_delta(pose, {R_delta, glm::dvec3(0.0)});
    EXPECT_EQ(out.t, pose.t);
    expect_near(out.R, R_delta * pose.R, 0.0);
  }
}

TEST(PoseUpdate, DeltaBetweenThenApplyReachesTarget) {
  std::mt19937 rng(2);
  for (int i = 0; i < 50; ++i) {
    const Pose from = random_pose(rng), to = random_pose(rng);
    expect_pose_near(apply_delta(from, delta_between(from, to)), to, 1e-9);
  }
}

TEST(PoseUpdate, ApplyThenDeltaBetweenRecoversDelta) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> v_xy(-0.1, 0.1), v_z(-0.5, 0.5);
  for (int i = 0; i < 50; ++i) {
    const Pose pose = random_pose(rng);
    const PoseDelta d{random_rotation(rng), {v_xy(rng), v_xy(rng), v_z(rng)}};
    const PoseDelta back = delta_between(pose, apply_delta(pose, d));
    expect_near(back.R_delta, d.R_delta, 1e-12);
    expect_near(back.v, d.v, 1e-12);
  }
}

TEST(PoseUpdate, NoOpIsIdentity) {
  const PoseDelta d = discrete_delta(0, 0, {}, kFx, kFy);
  EXPECT_EQ(d.R_delta, glm::dmat3(1.0));
  EXPECT_EQ(d.v, glm::dvec3(0.0));
  std::mt19937 rng(4);
  const Pose pose = random_pose(rng);
  const Pose out = apply_delta(pose, d);
  EXPECT_EQ(out.R, pose.R);
  expect_near(out.t, pose.t, 1e-12);
  EXPECT_EQ(inverse_rotation_action(0), 0);
  EXPECT_EQ(inverse_translation_action(0), 0);
}

// The table of pose_update.h, row by row: (axis, sign, large) of actions 1..12.
struct Expected {
  int axis;  // 0, 1, 2 = x, y, z
  double sign;
  bool large;
};
constexpr Expected kTable[kNumDiscreteActions] = {
    {-1, 0, false},                                                 // 0: no-op
    {0, +1, false}, {0, +1, true}, {0, -1, false}, {0, -1, true},   // 1-4: x
    {1, +1, false}, {1, +1, true}, {1, -1, false}, {1, -1, true},   // 5-8: y
    {2, +1, false}, {2, +1, true}, {2, -1, false}, {2, -1, true}};  // 9-12: z
Expected documented(int index) { return kTable[index]; }

TEST(PoseUpdate, EachRotationActionTurnsAboutItsAxisByItsAngle) {
  const DiscreteActionConfig config;
  for (int a = 1; a < kNumDiscreteActions; ++a) {
    SCOPED_TRACE("rotation action " + std::to_string(a));
    const Expected e = documented(a);
    const double angle =
        glm::radians(e.large ? config.rotation_large_deg : config.rotation_small_deg);
    const PoseDelta d = discrete_delta(a, 0, config, kFx, kFy);
    EXPECT_EQ(d.v, glm::dvec3(0.0));
    glm::dvec3 axis(0.0), b(0.0), c(0.0);
    axis[e.axis] = 1.0;
    b[(e.axis + 1) % 3] = 1.0;  // (axis, b, c) right-handed
    c[(e.axis + 2) % 3] = 1.0;
    expect_near(d.R_delta * axis, axis, 1e-15);
    EXPECT_NEAR(rotation_angle(d.R_delta), angle, 1e-12);
    EXPECT_NEAR(glm::dot(d.R_delta * b, c), e.sign * std::sin(angle), 1e-15);  // + turns b to c
  }
}

TEST(PoseUpdate, EachTranslationActionMovesTheProjectionOrDepthAsDocumented) {
  const DiscreteActionConfig config;
  const Pose pose{glm::dmat3(1.0), {30, -40, 900}};
  const glm::dvec2 uv = project(kK, pose.t);
  for (int a = 1; a < kNumDiscreteActions; ++a) {
    SCOPED_TRACE("translation action " + std::to_string(a));
    const Expected e = documented(a);
    const PoseDelta d = discrete_delta(0, a, config, kFx, kFy);
    EXPECT_EQ(d.R_delta, glm::dmat3(1.0));
    const Pose out = apply_delta(pose, d);
    const glm::dvec2 moved = project(kK, out.t) - uv;
    if (e.axis < 2) {
      const double px =
          e.sign * (e.large ? config.translation_large_px : config.translation_small_px);
      EXPECT_NEAR(moved[e.axis], px, 1e-9);
      EXPECT_NEAR(moved[1 - e.axis], 0.0, 1e-9);
      EXPECT_DOUBLE_EQ(out.t.z, pose.t.z);
    } else {
      const double v_z = e.sign * (e.large ? config.depth_large_log : config.depth_small_log);
      EXPECT_NEAR(out.t.z, pose.t.z * std::exp(-v_z), 1e-9);  // + brings the object closer
      EXPECT_NEAR(glm::length(moved), 0.0, 1e-9);             // the origin's ray is kept
    }
  }
}

TEST(PoseUpdate, EachActionsInverseUndoesIt) {
  const DiscreteActionConfig config;
  std::mt19937 rng(5);
  for (int a = 0; a < kNumDiscreteActions; ++a) {
    SCOPED_TRACE("action " + std::to_string(a));
    const int ri = inverse_rotation_action(a), ti = inverse_translation_action(a);
    EXPECT_EQ(inverse_rotation_action(ri), a);
    if (a != 0) {
      EXPECT_EQ(documented(ri).axis, documented(a).axis);
      EXPECT_EQ(documented(ri).large, documented(a).large);
      EXPECT_EQ(documented(ri).sign, -documented(a).sign);
    }
    const Pose pose = random_pose(rng);
    const Pose rotated = apply_delta(pose, discrete_delta(a, 0, config, kFx, kFy));
    expect_pose_near(apply_delta(rotated, discrete_delta(ri, 0, config, kFx, kFy)), pose, 1e-9);
    const Pose moved = apply_delta(pose, discrete_delta(0, a, config, kFx, kFy));
    expect_pose_near(apply_delta(moved, discrete_delta(0, ti, config, kFx, kFy)), pose, 1e-9);
    const Pose both = apply_delta(pose, discrete_delta(a, a, config, kFx, kFy));
    expect_pose_near(apply_delta(both, discrete_delta(ri, ti, config, kFx, kFy)), pose, 1e-9);
  }
}

// Steps a greedy policy needs on one axis to bring |error| within half a small step: large steps
// while the error is at least one large step, then small ones.
int greedy_steps(double error, double small, double large) {
  int n = 0;
  for (error = std::abs(error); error > small / 2; ++n)
    error = std::abs(error - (error >= large ? large : small));
  return n;
}

TEST(PoseUpdate, DefaultStepsCoverThePapersNoiseWithinAnEpisode) {
  // The step budget the header's defaults are sized for, axis by axis (rotations composed about
  // camera axes do not commute, so this is the budget, not a refinement): the worst start the
  // paper's redraw allows (45 deg on all three axes) and 2 sd of translation noise at 1 m, one
  // rotation and one translation op per step, fit a 50-step training episode.
  const DiscreteActionConfig c;
  const int rotation = 3 * greedy_steps(45.0, c.rotation_small_deg, c.rotation_large_deg);
  const int translation =
      greedy_steps(kFx * 40.0 / 1000.0, c.translation_small_px, c.translation_large_px) +
      greedy_steps(kFy * 40.0 / 1000.0, c.translation_small_px, c.translation_large_px) +
      greedy_steps(std::log(1100.0 / 1000.0), c.depth_small_log, c.depth_large_log);
  EXPECT_LE(std::max(rotation, translation), 50)
      << rotation << " rotation, " << translation << " translation steps";
  // One sd (15 deg per axis; 20, 20, 50 mm) takes well under half of that.
  EXPECT_LE(3 * greedy_steps(15.0, c.rotation_small_deg, c.rotation_large_deg), 15);
  EXPECT_LE(greedy_steps(kFx * 20.0 / 1000.0, c.translation_small_px, c.translation_large_px) +
                greedy_steps(kFy * 20.0 / 1000.0, c.translation_small_px, c.translation_large_px) +
                greedy_steps(std::log(1050.0 / 1000.0), c.depth_small_log, c.depth_large_log),
            15);
}

TEST(PoseUpdate, ContinuousDeltaMatchesQuaternionAndPixels) {
  const double angle = 0.3;
  // (w, x, y, z) = 2 (cos(a/2), sin(a/2), 0, 0): a rotation by a about x, normalised inside.
  const PoseDelta d = continuous_delta({2 * std::cos(angle / 2), 2 * std::sin(angle / 2), 0, 0},
                                       {3.0, -2.0, 0.02}, kFx, kFy);
  const glm::dmat3 expected = glm::dmat3(glm::rotate(glm::dmat4(1.0), angle, {1, 0, 0}));
  expect_near(d.R_delta, expected, 1e-15);
  expect_near(d.v, {3.0 / kFx, -2.0 / kFy, 0.02}, 1e-18);

  const Pose pose{glm::dmat3(1.0), {30, -40, 900}};
  const glm::dvec2 moved = project(kK, apply_delta(pose, d).t) - project(kK, pose.t);
  EXPECT_NEAR(moved.x, 3.0, 1e-9);
  EXPECT_NEAR(moved.y, -2.0, 1e-9);
}

TEST(PoseUpdate, ContinuousMatchesDiscreteUnits) {
  const DiscreteActionConfig config;
  const double half = glm::radians(config.rotation_large_deg) / 2;
  const PoseDelta c = continuous_delta({std::cos(half), 0, std::sin(half), 0},
                                       {config.translation_large_px, 0, 0}, kFx, kFy);
  const PoseDelta d =
      discrete_delta(6, 2, config, kFx, kFy);  // +y large rotation, +x large translation
  expect_near(c.R_delta, d.R_delta, 1e-15);
  expect_near(c.v, d.v, 1e-18);
}

TEST(PoseUpdate, InvalidInputThrows) {
  const PoseDelta none;
  expect_invalid([&] { apply_delta({glm::dmat3(1.0), {0, 0, 0}}, none); }, "z <= 0");
  expect_invalid([&] { apply_delta({glm::dmat3(1.0), {0, 0, -5}}, none); }, "z <= 0");
  expect_invalid(
      [&] {
        apply_delta({glm::dmat3(1.0), {kNaN, 0, 500}}, none);
      },
      "pose is not finite");
  Pose nan_r{glm::dmat3(1.0), {0, 0, 500}};
  nan_r.R[2][1] = kNaN;
  expect_invalid([&] { apply_delta(nan_r, none); }, "pose is not finite");
  expect_invalid(
      [&] {
        apply_delta({glm::dmat3(1.0), {0, 0, 500}}, {glm::dmat3(1.0), {0, kInf, 0}});
      },
      "delta is not finite");
  expect_invalid(
      [&] {
        apply_delta({glm::dmat3(1.0), {0, 0, 500}}, {glm::dmat3(1.0), {0, 0, 1e4}});
      },
      "new z");
  expect_invalid(
      [&] {
        delta_between({glm::dmat3(1.0), {0, 0, 500}}, {glm::dmat3(1.0), {0, 0, 0}});
      },
      "(to): pose has z <= 0");
  expect_invalid(
      [&] {
        delta_between({glm::dmat3(1.0), {0, 0, kInf}}, {glm::dmat3(1.0), {0, 0, 9}});
      },
      "(from): pose is not finite");

  expect_invalid([] { discrete_delta(13, 0, {}, kFx, kFy); }, "rotation");
  expect_invalid([] { discrete_delta(0, -1, {}, kFx, kFy); }, "translation");
  expect_invalid([] { discrete_delta(0, 0, {}, 0.0, kFy); }, "fx and fy");
  expect_invalid([] { discrete_delta(0, 0, {}, kFx, kNaN); }, "fx and fy");
  DiscreteActionConfig bad;
  bad.depth_large_log = -0.05;
  expect_invalid([&] { discrete_delta(0, 0, bad, kFx, kFy); }, "depth_large_log");
  expect_invalid([] { inverse_rotation_action(13); }, "outside [0, 13)");
  expect_invalid([] { inverse_translation_action(-1); }, "outside [0, 13)");

  expect_invalid([] { continuous_delta({0, 0, 0, 0}, {0, 0, 0}, kFx, kFy); }, "quaternion");
  expect_invalid([] { continuous_delta({1, kNaN, 0, 0}, {0, 0, 0}, kFx, kFy); }, "quaternion");
  expect_invalid([] { continuous_delta({1, 0, 0, 0}, {0, kInf, 0}, kFx, kFy); }, "translation");
  expect_invalid([] { continuous_delta({1, 0, 0, 0}, {0, 0, 0}, -1.0, kFy); }, "fx and fy");
}

}  // namespace
}  // namespace posefree
