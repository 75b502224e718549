// PPO's loss terms (Schulman et al. 2017) as PFRL weights them (docs/training.md), and the
// value loss of the off-policy V-trace updates. LibTorch: include only from train/*.cpp.
#pragma once

#include <span>

#include <torch/torch.h>

namespace posefree {

struct PpoLoss {
  torch::Tensor policy;   // -mean(min(ratio A, clip(ratio, 1 - eps, 1 + eps) A)), summed over surrogates
  torch::Tensor value;    // 0.5 mean((V - R)^2)
  torch::Tensor entropy;  // mean H
  torch::Tensor total;    // policy + value_coef value - entropy_coef entropy
  double clip_fraction = 0;  // share of samples whose ratio was clipped
  double approx_kl = 0;      // mean(old log p - new log p)
};

// One clipped surrogate: the log-probabilities of a (part of the) action under the new and the
// rollout's policy, and its advantages (already normalised if wanted). All [N].
struct Surrogate {
  torch::Tensor new_log_prob, old_log_prob, advantages;
};

// The policy term sums the surrogates' (one for the joint action, or one per head, each with its
// own ratio and advantage); clip_fraction is over samples and surrogates, approx_kl that of the
// whole action (the surrogates' log-probabilities summed). Other tensors [N].
PpoLoss ppo_loss(std::span<const Surrogate> surrogates, const torch::Tensor& values,
                 const torch::Tensor& returns, const torch::Tensor& entropy, double clip,
                 double value_coef, double entropy_coef);
// The paper's one joint surrogate.
PpoLoss ppo_loss(const torch::Tensor& new_log_prob, const torch::Tensor& old_log_prob,
                 const torch::Tensor& advantages, const torch::Tensor& values,
                 const torch::Tensor& returns, const torch::Tensor& entropy, double clip,
                 double value_coef, double entropy_coef);

// Zero mean, unit standard deviation (unchanged when N < 2 or the deviation vanishes).
torch::Tensor normalize_advantages(const torch::Tensor& advantages);

// Renderer-labelled training's loss: per head, the cross-entropy of the policy to the teacher's
// distribution (train/teacher.h), summed over the two heads and averaged over the N states:
//   L = mean_n [ -sum_a p_R(a | s_n) log pi_R(a | s_n) - sum_a p_T(a | s_n) log pi_T(a | s_n) ]
// It differs from KL(p_R || pi_R) + KL(p_T || pi_T) only by the teacher's entropy, which has no
// gradient; the KLs are reported. Logits and teacher distributions [N][13].
struct ImitationLoss {
  torch::Tensor total;                    // L
  double kl_rotation = 0, kl_translation = 0;  // mean KL(p || pi) per head
  // Share of states whose most likely op under the policy is one the teacher rates best.
  double agreement_rotation = 0, agreement_translation = 0;
};
ImitationLoss imitation_loss(const torch::Tensor& rotation_logits, const torch::Tensor& translation_logits,
                             const torch::Tensor& teacher_rotation, const torch::Tensor& teacher_translation);

// The mask head's loss (network.mask_head): the binary cross-entropy of its logits [N][h][w] to
// the target crops [N][H][W] (uint8, 0-255: ObservationConfig::target_crops) averaged over
// blocks to h x w (adaptive average pooling), as soft labels in [0, 1]; mean over N h w.
torch::Tensor mask_loss(const torch::Tensor& logits, const torch::Tensor& target_crops);

// The off-policy update's loss: value_coef * 0.5 mean((V - v_s)^2) over the V-trace targets.
torch::Tensor vtrace_value_loss(const torch::Tensor& values, const torch::Tensor& targets, double value_coef);

}  // namespace posefree
