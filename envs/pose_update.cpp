#include "envs/pose_update.h"
#include "engine/text.h"

#include <glm/gtc/quaternion.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

namespace posefree {
namespace {

bool all_finite(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

bool all_finite(const glm::dmat3& m) {
  return all_finite(m[0]) && all_finite(m[1]) && all_finite(m[2]);
}

void require_valid_pose(const Pose& pose, const char* where) {
  require(all_finite(pose.R) && all_finite(pose.t), std::string(where) + ": pose is not finite");
  require(pose.t.z > 0,
          std::string(where) + ": pose has z <= 0 (object not in front of the camera)");
}

void require_focal(double fx, double fy, const char* where) {
  require(std::isfinite(fx) && fx > 0 && std::isfinite(fy) && fy > 0,
          std::string(where) + ": fx and fy must be finite and > 0");
}

void require_step(double step, const char* name) {
  require(std::isfinite(step) && step > 0,
          std::string("discrete_delta: config.") + name + " must be finite and > 0");
}

void require_action(int action, const char* where) {
  require(action >= 0 && action < kNumDiscreteActions,
          std::string(where) + ": action index " + std::to_string(action) + " is outside [0, 13)");
}

// The (axis, sign, size) of a non-zero action index: index = 1 + 4 axis + 2 sign + size.
struct ActionCode {
  int axis;     // 0, 1, 2 = x, y, z
  double sign;  // +1 or -1
  bool large;
};

ActionCode decode(int action) {
  const int k = action - 1;
  return {k / 4, (k / 2) % 2 == 0 ? 1.0 : -1.0, k % 2 == 1};
}

// The inverse flips the sign bit: index' = 1 + 4 axis + 2 (1 - sign) + size; the no-op is its own.
int inverse_action(int action) {
  if (action == 0) return 0;
  return 1 + ((action - 1) ^ 2);
}

glm::dvec3 unit_axis(int axis) {
  glm::dvec3 e(0.0);
  e[axis] = 1.0;
  return e;
}

}  // namespace

Pose apply_delta(const Pose& pose, const PoseDelta& delta) {
  require_valid_pose(pose, "apply_delta");
  require(all_finite(delta.R_delta) && all_finite(delta.v), "apply_delta: delta is not finite");
  Pose out;
  out.R = delta.R_delta * pose.R;
  out.t.z = pose.t.z / std::exp(delta.v.z);
  out.t.x = out.t.z * (delta.v.x + pose.t.x / pose.t.z);
  out.t.y = out.t.z * (delta.v.y + pose.t.y / pose.t.z);
  require(all_finite(out.t) && out.t.z > 0,
          "apply_delta: |v_z| too large, the new z is 0 or infinite");
  return out;
}

PoseDelta delta_between(const Pose& from, const Pose& to) {
  require_valid_pose(from, "delta_between (from)");
  require_valid_pose(to, "delta_between (to)");
  PoseDelta d;
  d.R_delta = to.R * glm::transpose(from.R);
  d.v = {to.t.x / to.t.z - from.t.x / from.t.z, to.t.y / to.t.z - from.t.y / from.t.z,
         std::log(from.t.z / to.t.z)};
  return d;
}

PoseDelta discrete_delta(int rotation_action, int translation_action,
                         const DiscreteActionConfig& config, double fx, double fy) {
  require_action(rotation_action, "discrete_delta (rotation)");
  require_action(translation_action, "discrete_delta (translation)");
  require_focal(fx, fy, "discrete_delta");
  require_step(config.rotation_small_deg, "rotation_small_deg");
  require_step(config.rotation_large_deg, "rotation_large_deg");
  require_step(config.translation_small_px, "translation_small_px");
  require_step(config.translation_large_px, "translation_large_px");
  require_step(config.depth_small_log, "depth_small_log");
  require_step(config.depth_large_log, "depth_large_log");

  PoseDelta d;
  if (rotation_action != 0) {
    const ActionCode r = decode(rotation_action);
    const double deg = r.large ? config.rotation_large_deg : config.rotation_small_deg;
    d.R_delta = glm::mat3_cast(glm::angleAxis(r.sign * glm::radians(deg), unit_axis(r.axis)));
  }
  if (translation_action != 0) {
    const ActionCode t = decode(translation_action);
    const double px = t.large ? config.translation_large_px : config.translation_small_px;
    const double log_step = t.large ? config.depth_large_log : config.depth_small_log;
    const double step[3] = {px / fx, px / fy, log_step};
    d.v[t.axis] = t.sign * step[t.axis];
  }
  return d;
}

std::vector<std::pair<int, int>> discrete_candidates(bool joint) {
  std::vector<std::pair<int, int>> out;
  for (int r = 0; r < kNumDiscreteActions; ++r)
    for (int t = 0; t < kNumDiscreteActions; ++t)
      if ((r || t) && (joint || r == 0 || t == 0)) out.push_back({r, t});
  return out;
}

int inverse_rotation_action(int action) {
  require_action(action, "inverse_rotation_action");
  return inverse_action(action);
}

int inverse_translation_action(int action) {
  require_action(action, "inverse_translation_action");
  return inverse_action(action);
}

PoseDelta continuous_delta(const glm::dvec4& quaternion, const glm::dvec3& translation, double fx,
                           double fy) {
  const double norm = glm::length(quaternion);
  require(std::isfinite(norm) && norm > 0, "continuous_delta: quaternion is zero or not finite");
  require(all_finite(translation), "continuous_delta: translation is not finite");
  require_focal(fx, fy, "continuous_delta");
  const glm::dvec4 q = quaternion / norm;
  PoseDelta d;
  d.R_delta = glm::mat3_cast(glm::dquat(q[0], q[1], q[2], q[3]));  // glm::qua(w, x, y, z)
  d.v = {translation.x / fx, translation.y / fy, translation.z};
  return d;
}

}  // namespace posefree
