// An exponential moving (Polyak) average of a network's weights, for [ppo] weights_ema: after
// every optimiser step, average <- decay x average + (1 - decay) x weights. With a constant
// learning rate the weights keep moving around the optimum by about one step's size; the
// average sits near its middle, so the policy a run ends with does not depend on where in that
// motion the budget ran out (docs/training.md, "An average of the weights"). LibTorch: include
// only from train/*.cpp.
#pragma once

#include "train/policy.h"

namespace posefree {

// A network of the same architecture as `net` (its configuration and state size) holding a copy
// of its weights (parameters and buffers), with no gradients: the average's starting point.
PolicyNet weight_copy(const PolicyNet& net);

// average <- decay x average + (1 - decay) x net, tensor by tensor (parameters and buffers, in
// declaration order: both networks must have the same architecture). decay in [0, 1).
void update_weight_average(PolicyNet& average, const PolicyNet& net, double decay);

}  // namespace posefree
