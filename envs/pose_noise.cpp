#include "envs/pose_noise.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace posefree {
namespace {

void validate(const InitNoiseConfig& c) {
  const bool sd_ok = c.rotation_sd_deg >= 0 && c.translation_sd_mm.x >= 0 &&
                     c.translation_sd_mm.y >= 0 && c.translation_sd_mm.z >= 0;
  // Redrawing until every angle is within the maximum must be able to stop: a maximum of at
  // least half an sd accepts a draw with probability above 0.05.
  if (!sd_ok || !(c.rotation_max_deg >= 0.5 * c.rotation_sd_deg) || !(c.rotation_max_deg > 0))
    throw std::invalid_argument(
        "initial-pose noise: sds must be non-negative and rotation_max_deg positive and at least "
        "half of rotation_sd_deg");
}

glm::dmat3 about_axis(int axis, double radians) {
  const double c = std::cos(radians), s = std::sin(radians);
  glm::dmat3 R(1.0);  // GLM: R[column][row]
  const int i = (axis + 1) % 3, j = (axis + 2) % 3;
  R[i][i] = c;
  R[j][j] = c;
  R[i][j] = s;   // column i, row j: rotates axis i towards axis j (right-handed)
  R[j][i] = -s;
  return R;
}

}  // namespace

glm::dvec3 sample_rotation_noise_deg(std::mt19937_64& rng, const InitNoiseConfig& config) {
  validate(config);
  std::normal_distribution<double> angle(0.0, config.rotation_sd_deg);
  for (;;) {
    const glm::dvec3 a(angle(rng), angle(rng), angle(rng));
    if (std::abs(a.x) <= config.rotation_max_deg && std::abs(a.y) <= config.rotation_max_deg &&
        std::abs(a.z) <= config.rotation_max_deg)
      return a;
  }
}

glm::dmat3 rotation_from_angles_deg(const glm::dvec3& angles_deg) {
  const glm::dvec3 r = angles_deg * (std::numbers::pi / 180.0);
  return about_axis(2, r.z) * about_axis(1, r.y) * about_axis(0, r.x);
}

Pose perturb_pose(const Pose& gt, const InitNoiseConfig& config, std::mt19937_64& rng) {
  const glm::dmat3 R_noise = rotation_from_angles_deg(sample_rotation_noise_deg(rng, config));
  std::normal_distribution<double> unit(0.0, 1.0);
  const glm::dvec3 offset(unit(rng) * config.translation_sd_mm.x, unit(rng) * config.translation_sd_mm.y,
                          unit(rng) * config.translation_sd_mm.z);
  return {R_noise * nearest_rotation(gt.R), gt.t + offset};
}

}  // namespace posefree
