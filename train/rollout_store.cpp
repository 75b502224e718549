#include "train/rollout_store.h"

#include <cmath>

namespace posefree {

RolloutStore::RolloutStore(const TrainConfig& config, uint64_t seed)
    : n_steps_(config.vtrace.n_steps),
      segments_per_rollout_(config.env.num_envs * (config.ppo.rollout_steps - config.vtrace.n_steps + 1)),
      replay_(size_t(config.vtrace.replay_rollouts) * size_t(segments_per_rollout_),
              config.vtrace.priority_alpha, 1e-3, seed) {}

void RolloutStore::add(Rollout&& r) {
  // Segments of n steps starting at every t, for every environment, environment-major.
  std::vector<double> priorities;
  priorities.reserve(size_t(segments_per_rollout_));
  for (int b = 0; b < r.B; ++b)
    for (int t = 0; t + n_steps_ <= r.T; ++t) {
      double sum = 0;
      int count = 0;
      for (int q = 0; q < n_steps_; ++q) {
        const size_t k = r.index(t + q, b);
        if (r.valid[k]) sum += std::abs(r.advantages[k]), ++count;
      }
      priorities.push_back(count ? sum / count : 0.0);
    }
  const auto slots = replay_.add(priorities);
  const size_t ring = slots.front() / size_t(segments_per_rollout_);
  if (rollouts_.size() <= ring) rollouts_.resize(ring + 1);
  rollouts_[ring] = std::move(r);
}

RolloutStore::Segment RolloutStore::segment(size_t slot) const {
  const size_t ring = slot / size_t(segments_per_rollout_), k = slot % size_t(segments_per_rollout_);
  const Rollout& r = rollouts_.at(ring);
  const int starts_per_env = r.T - n_steps_ + 1;
  return {&r, int(k) / starts_per_env, int(k) % starts_per_env};
}

}  // namespace posefree
