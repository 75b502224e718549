// The mask-search teacher's per-head targets (train/teacher.h) against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <vector>

#include "train/teacher.h"

namespace posefree {
namespace {

constexpr int kN = kNumDiscreteActions;

TEST(Teacher, SingleOpScoresGiveEachHeadItsOwnValues) {
  std::vector<float> row(2 * kN, -0.01f);
  row[0] = row[kN] = 0.0f;  // the no-op, in both halves
  row[3] = 0.02f;           // rotation op 3 alone is the best rotation
  row[kN + 9] = 0.04f;      // translation op 9 alone the best translation
  const TeacherTargets hard = teacher_targets(row, ActionScores::kSingle, 0.0);
  EXPECT_EQ(hard.best_rotation, 3);
  EXPECT_EQ(hard.best_translation, 9);
  EXPECT_FLOAT_EQ(hard.rotation[3], 1.0f);
  EXPECT_FLOAT_EQ(hard.translation[9], 1.0f);
  EXPECT_FLOAT_EQ(std::accumulate(hard.rotation.begin(), hard.rotation.end(), 0.0f), 1.0f);
  // Temperature 0.01: p ~ exp(q / 0.01) = e^2 (op 3), e^0 (no-op), e^-1 (the 11 others);
  // sum = 7.389056 + 1 + 11 x 0.367879 = 12.435882.
  const TeacherTargets soft = teacher_targets(row, ActionScores::kSingle, 0.01);
  EXPECT_NEAR(soft.rotation[3], 7.389056 / 12.435882, 1e-5);
  EXPECT_NEAR(soft.rotation[0], 1.0 / 12.435882, 1e-5);
  EXPECT_NEAR(soft.rotation[12], 0.367879 / 12.435882, 1e-5);
  EXPECT_EQ(soft.best_rotation, 3);
  EXPECT_FLOAT_EQ(action_score(row, ActionScores::kSingle, 3, 0), 0.02f);
  EXPECT_FLOAT_EQ(action_score(row, ActionScores::kSingle, 0, 9), 0.04f);
  EXPECT_THROW(action_score(row, ActionScores::kSingle, 3, 9), std::invalid_argument);
}

TEST(Teacher, JointScoresRateAnOpByTheBestStepItTakesPartIn) {
  std::vector<float> row(kN * kN, -0.01f);
  row[0] = 0.0f;                // the no-op pair
  row[kN * 2 + 5] = 0.05f;      // {2, 5}: the best step
  row[kN * 7 + 0] = 0.03f;      // {7, 0}: rotation 7 with the translation no-op
  const TeacherTargets t = teacher_targets(row, ActionScores::kJoint, 0.0);
  EXPECT_EQ(t.best_rotation, 2);     // q_R(2) = 0.05 > q_R(7) = 0.03 > q_R(0) = 0
  EXPECT_EQ(t.best_translation, 5);  // q_T(5) = 0.05 > q_T(0) = max(0, 0.03) = 0.03
  EXPECT_FLOAT_EQ(t.rotation[2], 1.0f);
  EXPECT_FLOAT_EQ(t.translation[5], 1.0f);
  // With a temperature the runner-up ops keep weight: q_T(0) = 0.03 against q_T(5) = 0.05.
  const TeacherTargets soft = teacher_targets(row, ActionScores::kJoint, 0.01);
  EXPECT_NEAR(soft.translation[0] / soft.translation[5], std::exp(-2.0), 1e-5);
}

TEST(Teacher, AHeadWhoseBestOpGainsLessThanTheMarginIsLabelledWithItsNoOp) {
  std::vector<float> row(kN * kN, -0.01f);
  row[0] = 0.0f;                // the no-op pair
  row[kN * 2 + 5] = 0.05f;      // {2, 5}: the best step
  row[kN * 0 + 5] = 0.045f;     // {0, 5}: without the rotation almost as good
  // q_R(2) - q_R(0) = 0.005, q_T(5) - q_T(0) = 0.05 - 0.0 = 0.05.
  const TeacherTargets plain = teacher_targets(row, ActionScores::kJoint, 0.0);
  EXPECT_EQ(plain.best_rotation, 2);
  EXPECT_FLOAT_EQ(plain.rotation[2], 1.0f);
  const TeacherTargets gated = teacher_targets(row, ActionScores::kJoint, 0.0, std::nullopt, 0.01);
  EXPECT_EQ(gated.best_rotation, 0);  // the rotation gains 0.005 < 0.01: not taken
  EXPECT_FLOAT_EQ(gated.rotation[0], 1.0f);
  EXPECT_FLOAT_EQ(std::accumulate(gated.rotation.begin(), gated.rotation.end(), 0.0f), 1.0f);
  EXPECT_EQ(gated.best_translation, 5);  // the translation gains 0.05: kept
  EXPECT_FLOAT_EQ(gated.translation[5], 1.0f);
  // With a temperature too the gated head is the one-hot no-op; the other keeps its softmax.
  const TeacherTargets soft = teacher_targets(row, ActionScores::kJoint, 0.01, std::nullopt, 0.01);
  EXPECT_FLOAT_EQ(soft.rotation[0], 1.0f);
  EXPECT_LT(soft.translation[5], 1.0f);
  // A margin the rotation clears leaves the labels as they were.
  const TeacherTargets loose = teacher_targets(row, ActionScores::kJoint, 0.0, std::nullopt, 0.004);
  EXPECT_EQ(loose.best_rotation, 2);
  EXPECT_THROW(teacher_targets(row, ActionScores::kJoint, 0.0, std::nullopt, -0.1), std::invalid_argument);
}

TEST(Teacher, ConditionedOnTheStudentEachHeadRepliesToTheOtherHeadsOwnOp) {
  std::vector<float> row(kN * kN, -0.01f);
  row[0] = 0.0f;                // the no-op pair
  row[kN * 2 + 5] = 0.05f;      // {2, 5}: the best step
  row[kN * 7 + 0] = 0.03f;      // {7, 0}
  row[kN * 7 + 9] = 0.04f;      // {7, 9}: with rotation 7, translation 9 is the best reply
  row[kN * 4 + 5] = 0.02f;      // {4, 5}
  // The student turns by op 7 and moves by op 5: its translation head's values are the row of
  // rotation 7 (best: 9, not the joint argmax's 5), its rotation head's the column of
  // translation 5 (best: 2, 0.05 > 0.02 > -0.01).
  const TeacherTargets t = teacher_targets(row, ActionScores::kJoint, 0.0, StudentOps{7, 5});
  EXPECT_FLOAT_EQ(t.translation[9], 1.0f);
  EXPECT_FLOAT_EQ(t.translation[5], 0.0f);
  EXPECT_FLOAT_EQ(t.rotation[2], 1.0f);
  EXPECT_EQ(t.best_rotation, 2);     // the teacher's own action stays the joint argmax
  EXPECT_EQ(t.best_translation, 5);
  // Softmax over the same values: q_T(9) = 0.04 against q_T(0) = 0.03 (the row of rotation 7).
  const TeacherTargets soft = teacher_targets(row, ActionScores::kJoint, 0.01, StudentOps{7, 5});
  EXPECT_NEAR(soft.translation[0] / soft.translation[9], std::exp(-1.0), 1e-5);
  EXPECT_NEAR(soft.rotation[4] / soft.rotation[2], std::exp(-3.0), 1e-5);
  // A student at the joint argmax gets the joint argmax, as without conditioning.
  const TeacherTargets at_best = teacher_targets(row, ActionScores::kJoint, 0.0, StudentOps{2, 5});
  EXPECT_FLOAT_EQ(at_best.rotation[2], 1.0f);
  EXPECT_FLOAT_EQ(at_best.translation[5], 1.0f);
  std::vector<float> single(2 * kN, 0.0f);
  EXPECT_THROW(teacher_targets(single, ActionScores::kSingle, 0.0, StudentOps{1, 1}), std::invalid_argument);
  EXPECT_THROW(teacher_targets(row, ActionScores::kJoint, 0.0, StudentOps{kN, 0}), std::invalid_argument);
  EXPECT_THROW(teacher_targets(row, ActionScores::kJoint, 0.0, StudentOps{0, -1}), std::invalid_argument);
}

TEST(Teacher, TiesShareTheTargetAndBadRowsAreRefused) {
  const std::vector<float> flat(2 * kN, 0.0f);  // e.g. an object far from its target: no op helps
  const TeacherTargets t = teacher_targets(flat, ActionScores::kSingle, 0.0);
  for (int a = 0; a < kN; ++a) EXPECT_FLOAT_EQ(t.rotation[a], 1.0f / kN);
  EXPECT_EQ(t.best_rotation, 0);  // the lowest index: the no-op
  EXPECT_THROW(teacher_targets(flat, ActionScores::kJoint, 0.0), std::invalid_argument);  // 26 != 169
  EXPECT_THROW(teacher_targets(flat, ActionScores::kNone, 0.0), std::invalid_argument);
  EXPECT_THROW(teacher_targets(flat, ActionScores::kSingle, -1.0), std::invalid_argument);
  std::vector<float> nan = flat;
  nan[4] = std::nanf("");
  EXPECT_THROW(teacher_targets(nan, ActionScores::kSingle, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace posefree
