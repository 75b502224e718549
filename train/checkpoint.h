// RUN/checkpoint.pt: the network, Adam's state, the iteration, the sample count, the training
// configuration (TOML text, so a checkpoint says how to rebuild its network and environment),
// the replay's RNG and, with ppo.weights_ema, the average of the weights. Written atomically
// (engine/atomic_file.h): a run killed at any moment leaves the previous checkpoint or the new
// one. LibTorch: include only from train/*.cpp.
#pragma once

#include <filesystem>
#include <string>

#include <torch/torch.h>

#include "train/config.h"
#include "train/policy.h"

namespace posefree {

struct CheckpointInfo {
  int iteration = 0;
  int64_t samples = 0;
  std::string replay_rng;  // rl::PriorityReplay::State::rng
};

// `average`: the run's weight average (train/weight_average.h), or none.
void write_checkpoint(const std::filesystem::path& path, const PolicyNet& net,
                      const torch::optim::Optimizer& optimizer, const TrainConfig& config,
                      const CheckpointInfo& info, const PolicyNet* average = nullptr);

// RUN/policy.pt: the checkpoint without what only resuming needs (Adam's state, the replay's RNG),
// its weights in half precision: a sixth of its size, what refine and eval read and what a trained
// policy is shipped as (assets/policies/). Atomic too.
void write_policy(const std::filesystem::path& path, const PolicyNet& net, const TrainConfig& config,
                  const CheckpointInfo& info);

// Loads the network and optimiser state (which must have the checkpoint's shapes: build them
// from checkpoint_config()), and into `average` (when given) the checkpoint's weight average, or
// the network's weights where it has none (a run that starts averaging on resume). Throws
// std::invalid_argument naming the file for a missing, unreadable or mismatched checkpoint.
CheckpointInfo read_checkpoint(const std::filesystem::path& path, PolicyNet& net,
                               torch::optim::Optimizer& optimizer, PolicyNet* average = nullptr);

// The configuration a checkpoint was trained with.
TrainConfig checkpoint_config(const std::filesystem::path& path);

// A trained policy for inference: its training configuration and its network (float, eval mode),
// from a checkpoint or a policy file.
struct TrainedPolicy {
  TrainConfig config;
  PolicyNet net{nullptr};
};
TrainedPolicy load_policy(const std::filesystem::path& path);

}  // namespace posefree
