// Advantage and value targets for PFRL's composite optimisation: GAE(lambda) for the PPO update on
// fresh rollouts, n-step V-trace targets (IMPALA, Espeholt et al. 2018) for the value-only updates
// on replayed segments. Plain C++ so the trainer's LibTorch code only moves tensors in and out.
//
// Rollouts come from a vector environment with next-step autoreset: after a done step (terminated
// or truncated) of env b, s_{t+1} is that episode's final observation and step t+1 is a reset step
// (valid = 0) that gets no learning signal.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace posefree::rl {

// T steps x B environments, time-major: element (t, b) at index t * B + b.
struct RolloutView {
  int T = 0, B = 0;
  std::span<const float> rewards;                          // T * B
  std::span<const uint8_t> terminated, truncated, valid;   // T * B
  std::span<const float> values;                           // (T + 1) * B: V(s_0..s_T)
};

// GAE(lambda). For a valid step:
//   delta_t = r_t + gamma * (terminated_t ? 0 : V(s_{t+1})) - V(s_t)
//   A_t = delta_t + gamma * lambda * (terminated_t || truncated_t ? 0 : A_{t+1})   (A_T := 0)
//   returns_t = A_t + V(s_t).
// Invalid (reset) steps: A_t = 0, returns_t = V(s_t), and nothing flows from them into earlier steps.
// gamma and lambda in [0, 1]; advantages and returns have T * B elements. Throws
// std::invalid_argument on inconsistent sizes or bad parameters.
void gae(const RolloutView& rollout, float gamma, float lambda, std::span<float> advantages,
         std::span<float> returns);

// One segment of n consecutive steps of ONE environment, with the current value estimates.
struct VtraceSegment {
  std::span<const float> rewards;                          // n
  std::span<const uint8_t> terminated, truncated, valid;   // n
  std::span<const float> values;                           // n + 1: current V(s_0..s_n)
  std::span<const float> log_rhos;                         // n: log pi(a|s) - log mu(a|s)
};

struct VtraceParams {
  float gamma = 0.99f;
  float rho_bar = 1.0f;  // clips the TD-error weight: the fixed point's policy
  float c_bar = 1.0f;    // clips the trace: how far corrections travel; rho_bar >= c_bar > 0
};

struct VtraceResult {
  std::vector<float> targets;  // v_s, n
  std::vector<float> rhos;     // clipped rho_s, n (0 on invalid steps)
  std::vector<float> cs;       // clipped c_s, n (0 on invalid steps)
};

// rho_s = min(rho_bar, exp(log_rho_s)), c_s = min(c_bar, exp(log_rho_s)),
// delta_s = rho_s * (r_s + gamma * (terminated_s ? 0 : V(s_{s+1})) - V(s_s)),
// v_s = V(s_s) + delta_s + gamma * c_s * (v_{s+1} - V(s_{s+1})), the last term dropped when step s
// is terminated or truncated, and v_n - V(s_n) := 0 (bootstrap from the current V(s_n)).
// Invalid steps: v_s = V(s_s), rho = c = 0 (so they cut the continuation of the step before).
// Throws std::invalid_argument on inconsistent sizes, NaN log-ratios or bad parameters.
VtraceResult vtrace(const VtraceSegment& segment, const VtraceParams& params);

}  // namespace posefree::rl
