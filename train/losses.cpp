#include "train/losses.h"

namespace posefree {

PpoLoss ppo_loss(const torch::Tensor& new_log_prob, const torch::Tensor& old_log_prob,
                 const torch::Tensor& advantages, const torch::Tensor& values,
                 const torch::Tensor& returns, const torch::Tensor& entropy, double clip,
                 double value_coef, double entropy_coef) {
  PpoLoss l;
  const auto ratio = torch::exp(new_log_prob - old_log_prob);
  const auto clipped = torch::clamp(ratio, 1.0 - clip, 1.0 + clip);
  l.policy = -torch::min(ratio * advantages, clipped * advantages).mean();
  l.value = 0.5 * (values - returns).pow(2).mean();
  l.entropy = entropy.mean();
  l.total = l.policy + value_coef * l.value - entropy_coef * l.entropy;
  torch::NoGradGuard no_grad;
  l.clip_fraction = ((ratio - 1.0).abs() > clip).to(torch::kFloat32).mean().item<double>();
  l.approx_kl = (old_log_prob - new_log_prob).mean().item<double>();
  return l;
}

torch::Tensor normalize_advantages(const torch::Tensor& a) {
  if (a.numel() < 2) return a;
  const auto sd = a.std();
  if (sd.item<double>() < 1e-8) return a - a.mean();
  return (a - a.mean()) / (sd + 1e-8);
}

torch::Tensor vtrace_value_loss(const torch::Tensor& values, const torch::Tensor& targets, double value_coef) {
  return value_coef * 0.5 * (values - targets).pow(2).mean();
}

}  // namespace posefree
