#include "train/teacher.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace posefree {
namespace {

constexpr int kN = kNumDiscreteActions;
constexpr float kTie = 1e-6f;

int argmax(const std::array<float, kN>& q) { return int(std::max_element(q.begin(), q.end()) - q.begin()); }

void to_distribution(const std::array<float, kN>& q, double temperature, std::array<float, kN>& p) {
  const float top = q[argmax(q)];
  if (temperature == 0) {
    int ties = 0;
    for (float v : q) ties += v >= top - kTie;
    for (int a = 0; a < kN; ++a) p[a] = q[a] >= top - kTie ? 1.0f / float(ties) : 0.0f;
    return;
  }
  double sum = 0;
  std::array<double, kN> e{};
  for (int a = 0; a < kN; ++a) sum += e[a] = std::exp((double(q[a]) - top) / temperature);
  for (int a = 0; a < kN; ++a) p[a] = float(e[a] / sum);
}

}  // namespace

float action_score(std::span<const float> scores, ActionScores layout, int r, int t) {
  if (layout == ActionScores::kJoint) return scores[size_t(kN) * r + t];
  if (layout == ActionScores::kSingle && (r == 0 || t == 0)) return r ? scores[r] : scores[kN + t];
  throw std::invalid_argument("action_score: {" + std::to_string(r) + ", " + std::to_string(t) +
                              "} is not in a " + to_string(layout) + " row");
}

TeacherTargets teacher_targets(std::span<const float> scores, ActionScores layout, double temperature,
                               std::optional<StudentOps> student, double noop_margin) {
  if (layout == ActionScores::kNone || int(scores.size()) != action_score_count(layout))
    throw std::invalid_argument("teacher: a row of " + std::to_string(scores.size()) + " scores is not a " +
                                to_string(layout) + " row (" + std::to_string(action_score_count(layout)) + ")");
  if (!(temperature >= 0)) throw std::invalid_argument("teacher: temperature must be >= 0");
  if (!(noop_margin >= 0)) throw std::invalid_argument("teacher: the no-op margin must be >= 0");
  for (float v : scores)
    if (!std::isfinite(v)) throw std::invalid_argument("teacher: the action scores hold a non-finite value");
  if (student && layout != ActionScores::kJoint)
    throw std::invalid_argument("teacher: conditioning on the student's ops needs joint action scores");
  if (student && (student->rotation < 0 || student->rotation >= kN || student->translation < 0 ||
                  student->translation >= kN))
    throw std::invalid_argument("teacher: student ops {" + std::to_string(student->rotation) + ", " +
                                std::to_string(student->translation) + "} out of range");
  std::array<float, kN> q_rotation, q_translation;
  q_rotation.fill(-INFINITY);
  q_translation.fill(-INFINITY);
  for (int r = 0; r < kN; ++r)
    for (int t = 0; t < kN; ++t) {
      if (layout == ActionScores::kSingle && r && t) continue;
      const float v = action_score(scores, layout, r, t);
      if (layout == ActionScores::kJoint || t == 0) q_rotation[r] = std::max(q_rotation[r], v);
      if (layout == ActionScores::kJoint || r == 0) q_translation[t] = std::max(q_translation[t], v);
    }
  // Op 0 of a head is its no-op; a best op that gains less than the margin over it is not taken.
  const auto gains_little = [&](const std::array<float, kN>& q) { return q[argmax(q)] - q[0] < noop_margin; };
  TeacherTargets out;
  out.best_rotation = gains_little(q_rotation) ? 0 : argmax(q_rotation);  // the teacher's own action
  out.best_translation = gains_little(q_translation) ? 0 : argmax(q_translation);
  if (student)
    for (int a = 0; a < kN; ++a) {
      q_rotation[a] = action_score(scores, layout, a, student->translation);
      q_translation[a] = action_score(scores, layout, student->rotation, a);
    }
  const auto label = [&](const std::array<float, kN>& q, std::array<float, kN>& p) {
    if (noop_margin > 0 && gains_little(q)) {
      p.fill(0.f);
      p[0] = 1.f;
    } else {
      to_distribution(q, temperature, p);
    }
  };
  label(q_rotation, out.rotation);
  label(q_translation, out.translation);
  return out;
}

}  // namespace posefree
