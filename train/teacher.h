// The mask-search teacher of renderer-labelled training (docs/training.md): what each policy head
// should do in a state, from the environment's action scores of that state
// (BatchEnv::action_scores()): the reward every discrete action would pay, measured against the
// target mask by rendering it. No pose label enters, so training stays pose-free. Plain C++.
#pragma once

#include <array>
#include <optional>
#include <span>

#include "envs/batch_env.h"

namespace posefree {

// The teacher's view of one state, per head.
struct TeacherTargets {
  std::array<float, kNumDiscreteActions> rotation{}, translation{};  // distributions (sum 1)
  int best_rotation = 0, best_translation = 0;  // the teacher's own action: argmax, lowest on ties
};

// The student's own greedy ops in a state (each head's argmax).
struct StudentOps {
  int rotation = 0, translation = 0;
};

// The values of each head's ops in one row of action scores (layout: envs/batch_env.h),
//   kSingle: q_R(r) = score(r, 0),            q_T(t) = score(0, t)
//   kJoint:  q_R(r) = max_t score(r, t),      q_T(t) = max_r score(r, t)
// (with joint scores an op is worth the best the step reaches with it), and the distributions
//   p(a) = softmax(q / temperature)(a),  or with temperature 0: uniform over argmax q
// (values within 1e-6 of the maximum count as ties). best_rotation and best_translation are the
// argmaxes of those values: the teacher's own action, for DAgger.
// With `student` (`[imitation] condition_on_student`; kJoint rows only) the distributions are
// of each head's op valued beside the student's own op of the other head instead,
//   q_R(r) = score(r, student.translation),   q_T(t) = score(student.rotation, t):
// the heads act together, so a head's best op is the best reply to what the other head does,
// not to the other head's best op, which a student that cannot read rotation does not take
// (docs/training.md, "Each head's label given the student's other head"); the teacher's own
// action stays as above.
// With noop_margin > 0, a head whose best value gains less than noop_margin over its no-op's
// (op 0) gets the one-hot no-op as its distribution, and the teacher's own op of that head is
// the no-op (`[imitation] noop_margin`). Throws std::invalid_argument for a row of the wrong
// length, a non-finite score, kNone, a negative temperature or margin, or student ops with a
// kSingle row or out of range.
TeacherTargets teacher_targets(std::span<const float> scores, ActionScores layout, double temperature,
                               std::optional<StudentOps> student = std::nullopt, double noop_margin = 0);

// The score of action {rotation, translation} in a row. kSingle rows hold only pairs with at
// least one no-op; throws std::invalid_argument for another pair.
float action_score(std::span<const float> scores, ActionScores layout, int rotation, int translation);

}  // namespace posefree
