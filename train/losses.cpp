#include "train/losses.h"

namespace posefree {

PpoLoss ppo_loss(std::span<const Surrogate> surrogates, const torch::Tensor& values,
                 const torch::Tensor& returns, const torch::Tensor& entropy, double clip,
                 double value_coef, double entropy_coef) {
  PpoLoss l;
  l.policy = torch::zeros({});
  torch::Tensor log_ratio = torch::zeros_like(values), clipped_share = torch::zeros({});
  for (const Surrogate& s : surrogates) {
    const auto ratio = torch::exp(s.new_log_prob - s.old_log_prob);
    const auto clipped = torch::clamp(ratio, 1.0 - clip, 1.0 + clip);
    l.policy = l.policy - torch::min(ratio * s.advantages, clipped * s.advantages).mean();
    torch::NoGradGuard no_grad;
    log_ratio = log_ratio + (s.new_log_prob - s.old_log_prob);
    clipped_share = clipped_share + ((ratio - 1.0).abs() > clip).to(torch::kFloat32).mean();
  }
  l.value = 0.5 * (values - returns).pow(2).mean();
  l.entropy = entropy.mean();
  l.total = l.policy + value_coef * l.value - entropy_coef * l.entropy;
  l.clip_fraction = clipped_share.item<double>() / double(std::max<size_t>(surrogates.size(), 1));
  l.approx_kl = (-log_ratio).mean().item<double>();
  return l;
}

PpoLoss ppo_loss(const torch::Tensor& new_log_prob, const torch::Tensor& old_log_prob,
                 const torch::Tensor& advantages, const torch::Tensor& values,
                 const torch::Tensor& returns, const torch::Tensor& entropy, double clip,
                 double value_coef, double entropy_coef) {
  const Surrogate joint{new_log_prob, old_log_prob, advantages};
  return ppo_loss({&joint, 1}, values, returns, entropy, clip, value_coef, entropy_coef);
}

torch::Tensor normalize_advantages(const torch::Tensor& a) {
  if (a.numel() < 2) return a;
  const auto sd = a.std();
  if (sd.item<double>() < 1e-8) return a - a.mean();
  return (a - a.mean()) / (sd + 1e-8);
}

namespace {

struct HeadImitation {
  torch::Tensor cross_entropy;  // mean over rows
  double kl = 0, agreement = 0;
};

HeadImitation head_imitation(const torch::Tensor& logits, const torch::Tensor& teacher) {
  const auto log_pi = torch::log_softmax(logits, -1);
  HeadImitation h;
  h.cross_entropy = -(teacher * log_pi).sum(-1).mean();
  torch::NoGradGuard no_grad;
  // sum p log p with 0 log 0 = 0
  const auto teacher_entropy = -(teacher * torch::log(teacher.clamp_min(1e-30))).sum(-1).mean();
  h.kl = (h.cross_entropy - teacher_entropy).item<double>();
  const auto picked = teacher.gather(-1, logits.argmax(-1, true)).squeeze(-1);
  h.agreement = (picked >= std::get<0>(teacher.max(-1)) - 1e-6).to(torch::kFloat32).mean().item<double>();
  return h;
}

}  // namespace

ImitationLoss imitation_loss(const torch::Tensor& rotation_logits, const torch::Tensor& translation_logits,
                             const torch::Tensor& teacher_rotation, const torch::Tensor& teacher_translation) {
  const HeadImitation r = head_imitation(rotation_logits, teacher_rotation);
  const HeadImitation t = head_imitation(translation_logits, teacher_translation);
  return {r.cross_entropy + t.cross_entropy, r.kl, t.kl, r.agreement, t.agreement};
}

torch::Tensor mask_loss(const torch::Tensor& logits, const torch::Tensor& target_crops) {
  const auto soft = torch::adaptive_avg_pool2d(target_crops.to(torch::kFloat32).div(255.0).unsqueeze(1),
                                               {logits.size(1), logits.size(2)})
                        .squeeze(1);
  return torch::binary_cross_entropy_with_logits(logits, soft);
}

torch::Tensor vtrace_value_loss(const torch::Tensor& values, const torch::Tensor& targets, double value_coef) {
  return value_coef * 0.5 * (values - targets).pow(2).mean();
}

}  // namespace posefree
