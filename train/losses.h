// PPO's loss terms (Schulman et al. 2017) as PFRL weights them (REFERENCE.md section 1), and the
// value loss of the off-policy V-trace updates. LibTorch: include only from train/*.cpp.
#pragma once

#include <torch/torch.h>

namespace posefree {

struct PpoLoss {
  torch::Tensor policy;   // -mean(min(ratio A, clip(ratio, 1 - eps, 1 + eps) A))
  torch::Tensor value;    // 0.5 mean((V - R)^2)
  torch::Tensor entropy;  // mean H
  torch::Tensor total;    // policy + value_coef value - entropy_coef entropy
  double clip_fraction = 0;  // share of samples whose ratio was clipped
  double approx_kl = 0;      // mean(old log p - new log p)
};

// All tensors [N]; `advantages` already normalised if wanted.
PpoLoss ppo_loss(const torch::Tensor& new_log_prob, const torch::Tensor& old_log_prob,
                 const torch::Tensor& advantages, const torch::Tensor& values,
                 const torch::Tensor& returns, const torch::Tensor& entropy, double clip,
                 double value_coef, double entropy_coef);

// Zero mean, unit standard deviation (unchanged when N < 2 or the deviation vanishes).
torch::Tensor normalize_advantages(const torch::Tensor& advantages);

// The off-policy update's loss: value_coef * 0.5 mean((V - v_s)^2) over the V-trace targets.
torch::Tensor vtrace_value_loss(const torch::Tensor& values, const torch::Tensor& targets, double value_coef);

}  // namespace posefree
