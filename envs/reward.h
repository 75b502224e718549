// PFRL's reward from masks alone (docs/environment.md):
//   r = r_I + sigma_C r_C + sigma_G r_G
//   r_I = f(IoU_{k+1}) - f(IoU_k)                     IoU shaping, before -> after the step
//   r_C = min(||c_r - c_g||^(-1/2), 1)                 centring, rendered vs target centroid
//   r_G = 1 if IoU_{k+1} >= IoU_thr else 0             goal; the episode ends there
//   f(x) = x                      for x <  X_thr
//   f(x) = alpha x^2 - beta x     for x >= X_thr
// As printed, f drops from 0.5 to 0.05 at X_thr = 0.5 (f(1) = 2), so crossing IoU 0.5 upwards
// costs about -0.45 once. That is the default; continuous_f removes the drop (see below).
//
// centre_difference pays r_C(after) - r_C(before) instead of r_C: potential-based shaping (Ng,
// Harada and Russell 1999, who use gamma r_C(after) - r_C(before) and show that it keeps the
// optimal policy of r_I + r_G; without the gamma, which the environment does not know, the rest
// is a bonus of at most (1 - gamma) r_C a step). It sums over an episode to r_C(last) -
// r_C(first). The printed r_C pays up to 1 on every step, so an episode that
// reaches the goal (and terminates) forgoes up to 1 / (1 - gamma) of future r_C against
// sigma_G = 2 for the goal: it pays to stay just below IoU_thr, near the centre.
#pragma once

#include "engine/mask_stats.h"

#include <glm/glm.hpp>

#include <optional>

namespace posefree {

struct RewardConfig {
  double x_thr = 0.5;         // X_thr: IoU where f switches from x to alpha x^2 - beta x
  double iou_thr = 0.98;      // IoU_thr: goal when the IoU after the step is >= this
  double alpha = 3.8;         // alpha: quadratic coefficient of f above X_thr
  double beta = 1.8;          // beta: linear coefficient of f above X_thr
  double sigma_c = 1.0;       // sigma_C: weight of the centring reward r_C
  double sigma_g = 2.0;       // sigma_G: weight of the goal reward r_G
  bool continuous_f = false;  // use f_c (continuous at X_thr) instead of the printed f
  bool centre_difference = false;  // r_C as a difference, r_C(after) - r_C(before) (see below)
};

// The printed f, or with config.continuous_f the "continuous f" variant f_c, which shifts the
// upper branch so that it meets the lower one at X_thr (same slope, no drop):
//   f(x)   = x                                          x <  X_thr
//   f(x)   = alpha x^2 - beta x                         x >= X_thr
//   f_c(x) = alpha x^2 - beta x + (X_thr - alpha X_thr^2 + beta X_thr)   x >= X_thr
// With the defaults f_c(x) = 3.8 x^2 - 1.8 x + 0.45 above 0.5, f_c(0.5) = 0.5, f_c(1) = 2.45.
double iou_shaping(double iou, const RewardConfig& config);

// r_C = min(d^(-1/2), 1), d = ||rendered - target|| in pixels; equal to 1 for d <= 1 (so d = 0
// is 1, no division by zero). No centroid, no centring reward: 0 when either mask is empty.
double centre_reward(const std::optional<glm::dvec2>& rendered,
                     const std::optional<glm::dvec2>& target);

// Each term of one step's reward, unweighted, and the weighted total for the step info.
struct RewardTerms {
  double iou_term = 0;     // r_I = f(IoU after) - f(IoU before)
  double centre_term = 0;  // r_C, from the rendered mask's centroid after the step (or its change)
  double goal_term = 0;    // r_G: 1 when goal, else 0
  double total = 0;        // r_I + sigma_C r_C + sigma_G r_G
  bool goal = false;       // IoU after the step >= IoU_thr: the episode terminates
};

// The reward of the step from `before` to `after` (rendered masks at the old and the new pose,
// each against the target mask). IoU_k in the goal test is the IoU *after* the step: the episode
// ends when the new pose reaches the goal. target_centroid: centroid of the target mask (empty
// when the target mask is empty); the rendered centroid is after.centroid.
RewardTerms compute_reward(const MaskStats& before, const MaskStats& after,
                           const std::optional<glm::dvec2>& target_centroid,
                           const RewardConfig& config);

}  // namespace posefree
