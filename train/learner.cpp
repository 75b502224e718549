// The minibatch step every update shares (train/updates.h), and the agreements that keep the
// ranks of a data-parallel run (train/distributed.h) taking the same steps.
#include <cmath>

#include "train/distributed.h"
#include "train/updates.h"
#include "train/weight_average.h"

namespace posefree {

void Learner::step(int64_t samples) {
  const auto parameters = net->parameters();
  if (replicas) replicas->average_gradients(parameters, double(samples));
  torch::nn::utils::clip_grad_norm_(parameters, config.ppo.max_grad_norm);
  optimizer.step();
  if (average) update_weight_average(average, net, config.ppo.weights_ema);
}

int64_t Learner::agreed_count(int64_t own) const {
  if (!replicas || replicas->world_size() == 1) return own;
  return int64_t(std::ceil(replicas->sum(double(own)) / replicas->world_size()));
}

bool Learner::any(bool own) const { return replicas ? replicas->any(own) : own; }

}  // namespace posefree
