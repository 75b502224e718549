// The last vtrace.replay_rollouts rollouts, kept for the updates that reuse them: the priority
// replay of V-trace segments (n steps of one environment, train/replay.h), and the aggregate
// dataset of renderer-labelled training (every labelled state of the stored rollouts). A ring:
// the oldest rollout goes when a new one comes. LibTorch: include only from train/*.cpp.
#pragma once

#include <vector>

#include "train/config.h"
#include "train/replay.h"
#include "train/rollout.h"

namespace posefree {

class RolloutStore {
 public:
  RolloutStore(const TrainConfig& config, uint64_t seed);

  // Stores `r` (which must have its advantages), entering its segments into the replay with
  // priority = mean |GAE advantage| over their valid steps.
  void add(Rollout&& r);

  // Where a replay slot's segment lies: rollout, environment and first step.
  struct Segment {
    const Rollout* rollout = nullptr;
    int b = 0, t = 0;
  };
  Segment segment(size_t slot) const;
  rl::PriorityReplay& replay() { return replay_; }
  const rl::PriorityReplay& replay() const { return replay_; }

  size_t size() const { return rollouts_.size(); }  // rollouts stored
  const Rollout& rollout(size_t i) const { return rollouts_.at(i); }

 private:
  int n_steps_, segments_per_rollout_;
  rl::PriorityReplay replay_;
  std::vector<Rollout> rollouts_;  // by ring position
};

}  // namespace posefree
