// The policy and value network of PFRL (docs/training.md) and its action distributions.
// LibTorch: include only from train/*.cpp.
//
//   state [N][H][W][8] uint8 ─► backbone (convolutions) ─► flatten ─┬─► rotation branch (2 FC)
//                                                                    └─► translation branch (2 FC)
//   rotation branch ─► rotation head: 13 logits (discrete) or 4 Gaussian means (quaternion)
//   translation branch ─► translation head: 13 logits or 3 Gaussian means (du, dv, v_z)
//   [rotation features, translation features] ─► value head (2 FC) ─► V(s)
//   flatten ─► mask head (1 FC, network.mask_head only) ─► target mask logits at 1/4 the state size
// With network.segmenter, before the backbone:
//   state channels 0-3 (observed RGB, box) ─► segmenter (5 convolutions) ─► target mask logits at
//   the state's size ─► sigmoid, a ninth channel of the backbone's input (detached)
#pragma once

#include <torch/torch.h>

#include "train/config.h"

namespace posefree {

struct PolicyOutput {
  torch::Tensor rotation;     // [N][13] logits, or [N][4] means
  torch::Tensor translation;  // [N][13] logits, or [N][3] means
  torch::Tensor value;        // [N]
  // Logits of the target mask: [N][H / 4][W / 4] (mask_head), [N][H][W] (segmenter); undefined
  // without either.
  torch::Tensor mask;
};

// network.segmenter's net: [N][4][H][W] (the scaled observed RGB and box channels) to [N][H][W]
// target mask logits.
class SegmenterImpl : public torch::nn::Module {
 public:
  SegmenterImpl();
  torch::Tensor forward(const torch::Tensor& x);

 private:
  torch::nn::Sequential down1{nullptr}, down2{nullptr}, context{nullptr}, up{nullptr};
  torch::nn::Conv2d logits{nullptr};
};
TORCH_MODULE(Segmenter);

class PolicyNetImpl : public torch::nn::Module {
 public:
  // The backbone's flattened size depends on the state size, which is fixed per network.
  PolicyNetImpl(const NetworkConfig& config, int state_width, int state_height);
  // `states`: [N][H][W][8] uint8 as the environment hands them (scaled to [-0.5, 0.5] here).
  PolicyOutput forward(const torch::Tensor& states);

  const NetworkConfig& config() const { return config_; }
  int state_width() const { return state_width_; }
  int state_height() const { return state_height_; }
  // Continuous mode: state-independent log standard deviations of the 7 Gaussians.
  torch::Tensor log_std;

 private:
  NetworkConfig config_;
  int state_width_, state_height_;
  torch::nn::Sequential backbone{nullptr};
  torch::nn::Sequential rotation_branch{nullptr}, translation_branch{nullptr}, value_head{nullptr};
  torch::nn::Linear rotation_head{nullptr}, translation_head{nullptr}, mask_head{nullptr};
  Segmenter segmenter{nullptr};
  int64_t mask_height_ = 0, mask_width_ = 0;
};
TORCH_MODULE(PolicyNet);

// Actions as tensors: discrete [N][2] int64 (rotation, translation index); continuous
// [N][kContinuousActionSize] float (quaternion offsets 4, translation 3; see continuous_action()).
constexpr int64_t kContinuousActionSize = 7;
// The mask head's output size for a state size: a quarter, at least 1.
int mask_head_size(int state_size);

struct ActionSample {
  torch::Tensor actions;
  torch::Tensor log_prob;  // [N]
};

// One head's log-probability per row: log softmax(logits)[index].
torch::Tensor categorical_log_prob(const torch::Tensor& logits, const torch::Tensor& index);
// -sum p log p per row.
torch::Tensor categorical_entropy(const torch::Tensor& logits);

// Exploration noise: uniforms in (0, 1), [B][draws], row b belonging to the episode in global
// slot first_slot + b. Each number is a hash of (seed, slot, step, draw), so an episode's actions
// do not depend on the batch it shares: the slots of a data-parallel run's ranks are one
// process's batch cut in pieces, and explore as it would (docs/distributed.md).
torch::Tensor slot_uniforms(uint64_t seed, int64_t first_slot, int64_t B, int64_t step, int64_t draws);
// Uniforms sample_actions() takes per row: one per discrete head, two per Gaussian dimension.
int64_t action_draws(bool discrete);

// Samples actions and their log-probabilities from row-wise uniforms ([N][action_draws],
// slot_uniforms()): each discrete head by inverting its CDF, the Gaussian by Box-Muller.
ActionSample sample_actions(const PolicyOutput& out, const torch::Tensor& log_std, bool discrete,
                            const torch::Tensor& uniforms);
// The most likely actions: each head's argmax, or the Gaussian's mean.
torch::Tensor greedy_actions(const PolicyOutput& out, bool discrete);
// Log-probability [N] of given actions and the entropy [N] of the distributions.
torch::Tensor log_prob(const PolicyOutput& out, const torch::Tensor& log_std, bool discrete,
                       const torch::Tensor& actions);
torch::Tensor entropy(const PolicyOutput& out, const torch::Tensor& log_std, bool discrete);

// The environment action of a continuous sample a (7 numbers): quaternion (1 + 0.05 a0, 0.05 a1,
// 0.05 a2, 0.05 a3) (about 6 degrees for a unit sample on one axis) and translation
// (5 a4 px, 5 a5 px, 0.05 a6), the scale of the discrete actions' large steps.
ContinuousAction continuous_action(const float* a);

}  // namespace posefree
