// The smallest training configuration the trainer's tests run (seconds an iteration): 4
// environments of 8-step episodes, 32x24 states, a 64x48 reward frame, PPO minibatches of 16 over
// 2 epochs, V-trace on the current rollout alone, no held-out evaluation, 2 iterations.
#pragma once

#include "train/config.h"

namespace posefree::testing {

inline TrainConfig tiny_train_config() {
  TrainConfig c;
  c.env.num_envs = 4;
  c.env.max_steps = 8;
  c.env.observation = {.width = 32, .height = 24};
  c.env.frame = {.width = 64, .height = 48};
  c.ppo.rollout_steps = 8;
  c.ppo.batch = 16;
  c.ppo.epochs = 2;
  c.vtrace.n_steps = 3;
  c.vtrace.batch = 8;
  c.vtrace.replay_rollouts = 1;  // the replay then holds only the current rollout, as after a resume
  c.vtrace.on_off_ratio = 2;
  c.run.eval_every = 0;
  c.run.iterations = 2;
  return c;
}

}  // namespace posefree::testing
