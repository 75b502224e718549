// The three kinds of parameter update of a training iteration (docs/training.md, "One
// iteration"), each one function: PPO on the fresh rollout, V-trace value updates on replayed
// segments, and the imitation update of renderer-labelled training on the stored rollouts'
// labelled states. LibTorch: include only from train/*.cpp.
#pragma once

#include <torch/torch.h>

#include "train/config.h"
#include "train/policy.h"
#include "train/rollout.h"
#include "train/rollout_store.h"

namespace posefree {

class DataParallel;

// What the updates are applied with.
struct Learner {
  PolicyNet& net;
  torch::optim::Optimizer& optimizer;
  const TrainConfig& config;
  torch::Generator& generator;  // minibatch order and sampling
  // The run's other ranks (train/distributed.h), or none: every minibatch step's gradients are
  // averaged over them before clipping, and every rank takes the same number of steps.
  DataParallel* replicas = nullptr;
  // With ppo.weights_ema: the average of the weights, updated after every step.
  PolicyNet average{nullptr};

  // After backward() of a loss that is a mean over `samples` samples: the gradients averaged over
  // the ranks weighted by their samples (so the step is the one on all ranks' samples together),
  // clipped to ppo.max_grad_norm, the optimizer's step, and the average's update.
  void step(int64_t samples);
  // How many minibatch steps every rank takes, from this rank's own count: their mean over the
  // ranks, rounded up (the ranks' rollouts have different numbers of valid steps).
  int64_t agreed_count(int64_t own) const;
  // True on every rank when `own` is true on any.
  bool any(bool own) const;
};

struct PpoMetrics {
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
  double imitation_loss = 0;  // with imitation.ppo_coef > 0
  int updates = 0;            // minibatch steps taken (fewer than epochs x minibatches after a KL stop)
  int64_t samples = 0;        // samples through the network
};

// ppo.epochs passes of minibatches of ppo.batch over the rollout's valid steps: clipped surrogate
// (one joint, or one per head with ppo.head_baselines) + value_coef x value loss - entropy_coef x
// entropy, + imitation.ppo_coef x the imitation loss on labelled steps when asked.
PpoMetrics ppo_update(Learner& learner, const Rollout& rollout, double imitation_coef);

struct VtraceMetrics {
  double value_loss = 0, rho = 0, rho_clipped = 0, target = 0;
  int updates = 0;
  int64_t samples = 0;
};

// `count` value-only updates, each on vtrace.batch segments drawn from the replay with n-step
// V-trace targets under the current policy; the segments' priorities become their mean
// |v_s - V(s)|.
VtraceMetrics vtrace_update(Learner& learner, RolloutStore& store, int count);

struct ImitationMetrics {
  double loss = 0, kl_rotation = 0, kl_translation = 0, agreement_rotation = 0,
         agreement_translation = 0, value_loss = 0;
  double mask_loss = 0;  // with network.mask_head
  int updates = 0;
  int64_t samples = 0;
};

// imitation.epochs x (new labelled states) / imitation.batch minibatch steps, each on
// imitation.batch labelled states drawn uniformly from all stored rollouts (DAgger's aggregate):
// the imitation loss (train/losses.h) + value_coef x 0.5 (V - GAE return)^2, + mask_coef x the
// mask loss with network.mask_head.
ImitationMetrics imitation_update(Learner& learner, const RolloutStore& store, int64_t new_labelled);

}  // namespace posefree
