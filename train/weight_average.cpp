#include "train/weight_average.h"

#include <stdexcept>

namespace posefree {
namespace {

// Every tensor of a network's state, parameters then buffers, in declaration order.
std::vector<torch::Tensor> state_tensors(const PolicyNet& net) {
  std::vector<torch::Tensor> all = net->parameters();
  for (const auto& b : net->buffers()) all.push_back(b);
  return all;
}

}  // namespace

PolicyNet weight_copy(const PolicyNet& net) {
  PolicyNet copy(net->config(), net->state_width(), net->state_height());
  torch::NoGradGuard no_grad;
  const auto from = state_tensors(net), into = state_tensors(copy);
  for (size_t i = 0; i < from.size(); ++i) into[i].copy_(from[i]);
  for (auto& p : copy->parameters()) p.set_requires_grad(false);
  return copy;
}

void update_weight_average(PolicyNet& average, const PolicyNet& net, double decay) {
  if (!(decay >= 0 && decay < 1)) throw std::invalid_argument("update_weight_average: decay must be in [0, 1)");
  torch::NoGradGuard no_grad;
  const auto from = state_tensors(net), into = state_tensors(average);
  if (from.size() != into.size()) throw std::logic_error("update_weight_average: networks of different shapes");
  // lerp_: into + (1 - decay) (from - into), one pass per tensor; a count is copied, not averaged.
  for (size_t i = 0; i < from.size(); ++i) {
    if (into[i].is_floating_point())
      into[i].lerp_(from[i], 1 - decay);
    else
      into[i].copy_(from[i]);
  }
}

}  // namespace posefree
