#include "engine/geometry.h"

#include <algorithm>
#include <cmath>

namespace posefree {

Pose pose_from_bop(const std::array<double, 9>& R, const std::array<double, 3>& t) {
  Pose pose;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) pose.R[c][r] = R[r * 3 + c];  // GLM indexes [column][row]
  pose.t = {t[0], t[1], t[2]};
  return pose;
}

std::array<double, 9> rotation_to_bop(const glm::dmat3& R) {
  std::array<double, 9> out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r * 3 + c] = R[c][r];
  return out;
}

glm::dmat3 nearest_rotation(const glm::dmat3& R) {
  glm::dmat3 X = R;
  // Quadratic convergence: from LM-O's worst (0.014 off) 5 iterations reach rounding.
  for (int i = 0; i < 8; ++i) X = 0.5 * (X + glm::transpose(glm::inverse(X)));
  return X;
}

double rotation_deviation(const glm::dmat3& R) {
  const glm::dmat3 should_be_identity = glm::transpose(R) * R;
  double deviation = std::abs(glm::determinant(R) - 1.0);
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      if (!std::isfinite(R[c][r])) return std::nan("");
      deviation = std::max(deviation, std::abs(should_be_identity[c][r] - (r == c ? 1.0 : 0.0)));
    }
  return deviation;
}

bool is_valid_pose(const Pose& pose, double tol) {
  for (int c = 0; c < 3; ++c)
    if (!std::isfinite(pose.t[c])) return false;
  return rotation_deviation(pose.R) <= tol;  // false for NaN
}

Intrinsics intrinsics_from_K(const std::array<double, 9>& K) {
  return {K[0], K[4], K[2], K[5]};
}

Intrinsics crop_intrinsics(const Intrinsics& K, const Window& w, int out_w, int out_h) {
  const double sx = out_w / w.width;
  const double sy = out_h / w.height;
  // u' + 0.5 = (u + 0.5 - w.x) * sx  =>  cx' = (cx + 0.5 - w.x) * sx - 0.5
  return {K.fx * sx, K.fy * sy, (K.cx + 0.5 - w.x) * sx - 0.5, (K.cy + 0.5 - w.y) * sy - 0.5};
}

glm::dvec2 project(const Intrinsics& K, const glm::dvec3& p) {
  return {K.fx * p.x / p.z + K.cx, K.fy * p.y / p.z + K.cy};
}

}  // namespace posefree
