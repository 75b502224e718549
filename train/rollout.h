// One rollout of the batched environment: the policy (and, in renderer-labelled training, the
// teacher) acts in every episode for ppo.rollout_steps steps, and everything the updates need is
// kept, time-major. LibTorch: include only from train/*.cpp.
#pragma once

#include <cstdint>
#include <vector>

#include <torch/torch.h>

#include "envs/batch_env.h"
#include "train/config.h"
#include "train/policy.h"

namespace posefree {

// A rollout's data, [T][B] (states and values [T + 1][B]).
struct Rollout {
  int T = 0, B = 0;
  torch::Tensor states;     // [T + 1][B][H][W][8] uint8, as the environment showed them
  torch::Tensor target_crops;  // [T + 1][B][H][W] uint8 with network.mask_head (its label)
  torch::Tensor actions;    // [T][B][2] int64 (discrete) or [T][B][7] float
  torch::Tensor log_probs;  // [T][B]: the behaviour policy's log-probability of the action taken
  std::vector<float> rewards, values, advantages, returns;
  std::vector<uint8_t> terminated, truncated;
  std::vector<uint8_t> valid;  // 0 for the reset steps of next-step autoreset (action ignored)
  // With teacher targets: the teacher's per-head distributions of the state each step started
  // from (train/teacher.h), where `labelled`.
  torch::Tensor teacher_rotation, teacher_translation;  // [T][B][13]
  std::vector<uint8_t> labelled;
  // With head baselines: the rotation head's part of log_probs, and what the step's rotation op
  // alone and its translation op alone would have paid (the state's action scores).
  torch::Tensor rotation_log_probs;
  std::vector<float> rotation_only, translation_only;

  size_t index(int t, int b) const { return size_t(t) * B + b; }
};

// An episode that ended during a rollout.
struct EndedEpisode {
  const BopAnnotation* annotation = nullptr;
  Pose pose;  // final
  double iou = 0, episode_return = 0;
  bool goal = false;
};

struct RolloutOptions {
  uint64_t reset_seed = 0;      // the rollout starts from env.reset(reset_seed)
  // Seed of the exploration noise (slot_uniforms() of the environment's global slots: the
  // policy's samples and DAgger's coin), so that each episode's noise is its slot's own.
  uint64_t exploration_seed = 0;
  // DAgger's mixing: each labelled step takes the teacher's action with this probability
  // instead of the policy's sample. The behaviour log-probability is then the mixture's.
  double teacher_share = 0;
  bool teacher_targets = false;  // keep the teacher's distributions (needs action scores)
  bool head_baselines = false;   // keep the single-op rewards (needs action scores)
};

struct RolloutLog {
  int64_t samples = 0;        // valid steps
  double mean_iou = 0;        // over valid steps
  double teacher_steps = 0;   // share of valid steps the teacher took
  double env_s = 0, inference_s = 0;
  std::vector<EndedEpisode> ended;
};

// Resets `env`, steps it config.ppo.rollout_steps times and fills `r` (GAE advantages and
// returns with config.ppo's gamma and lambda included). Teacher targets and head baselines need
// the environment's action scores on (discrete actions).
RolloutLog collect_rollout(BatchEnv& env, PolicyNet& net, const TrainConfig& config,
                           const RolloutOptions& options, Rollout& r);

// The environment's state batch as a [B][H][W][8] uint8 tensor over its own memory (no copy).
torch::Tensor state_tensor(const BatchEnv& env);

}  // namespace posefree
