#include "envs/reward.h"

#include <cmath>

namespace posefree {

double iou_shaping(double iou, const RewardConfig& c) {
  if (iou < c.x_thr) return iou;
  const double upper = c.alpha * iou * iou - c.beta * iou;
  if (!c.continuous_f) return upper;
  return upper + (c.x_thr - (c.alpha * c.x_thr * c.x_thr - c.beta * c.x_thr));
}

double centre_reward(const std::optional<glm::dvec2>& rendered,
                     const std::optional<glm::dvec2>& target) {
  if (!rendered || !target) return 0.0;
  const double d = glm::length(*rendered - *target);
  return d <= 1.0 ? 1.0 : 1.0 / std::sqrt(d);
}

RewardTerms compute_reward(const MaskStats& before, const MaskStats& after,
                           const std::optional<glm::dvec2>& target_centroid,
                           const RewardConfig& config) {
  RewardTerms r;
  r.iou_term = iou_shaping(after.iou(), config) - iou_shaping(before.iou(), config);
  r.centre_term = centre_reward(after.centroid, target_centroid);
  if (config.centre_difference) r.centre_term -= centre_reward(before.centroid, target_centroid);
  r.goal = after.iou() >= config.iou_thr;
  r.goal_term = r.goal ? 1.0 : 0.0;
  r.total = r.iou_term + config.sigma_c * r.centre_term + config.sigma_g * r.goal_term;
  return r;
}

}  // namespace posefree
