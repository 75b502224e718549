// Every hyperparameter of a training run, with the paper's values as defaults where the paper
// gives one (REFERENCE.md section 1). A run's configuration is a TOML file with the same names
// in the same tables; anything not in the file keeps its default, an unknown key is an error.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "envs/batch_env.h"
#include "envs/pose_noise.h"

namespace posefree {

struct NetworkConfig {
  std::string backbone = "light";  // "flownet": the paper's (FlowNet-S's first 10 convs); "light": for CPUs
  int hidden = 256;                // paper: 2 FC layers of 256 per branch
  bool discrete = true;            // paper's better mode: 13 + 13 categorical; false: Gaussian
};

struct PpoConfig {
  double lr = 1e-4;            // paper: 1e-4 (Adam); default_train_config(): 3e-4
  double gamma = 0.99;         // discount (paper: not printed; default_train_config(): 0.9)
  double gae_lambda = 0.95;    // GAE lambda for the advantages (not printed; there: 0.9)
  double clip = 0.2;           // PPO ratio clip epsilon (not printed; PPO's default)
  double value_coef = 0.5;     // paper: lambda_v 0.5
  double entropy_coef = 0.001; // paper: lambda_e 0.001
  int batch = 256;             // paper: 256 samples per minibatch
  int epochs = 4;              // passes over each rollout
  // Early stop (as in Stable-Baselines3): the rollout's remaining minibatches are skipped once
  // one's approximate KL to the rollout policy exceeds 1.5 x target_kl. 0: off (the paper's
  // PPO, every epoch runs).
  double target_kl = 0;
  int rollout_steps = 50;      // steps per environment per rollout: one episode length, so that
                               // every episode of a rollout starts fresh and truncation is seen
  double max_grad_norm = 1.0;  // gradient clipping (global L2 norm)
  bool normalize_advantages = true;
  // Discrete actions: one clipped surrogate per head, each with its own advantage. The rotation
  // head's is the step's advantage minus what the translation op alone would have paid (and vice
  // versa), scored by the environment beside the step (EnvConfig::single_op_rewards): a baseline
  // that does not depend on the head's own action, so the gradient stays unbiased while the other
  // head's share of the reward stops being noise to it. false: the paper's one joint surrogate.
  bool head_baselines = false;
};

struct VtraceConfig {
  int n_steps = 5;            // n of the n-step V-trace targets
  double rho_bar = 1.0;       // importance-weight truncation of the TD terms (rho_bar >= c_bar)
  double c_bar = 1.0;         // truncation of the trace coefficients
  int on_off_ratio = 4;       // paper: 4 on-policy updates to 1 off-policy value update
  int replay_rollouts = 8;    // rollouts kept in the replay buffer
  int batch = 64;             // segments per off-policy update (n + 1 states each: 64 x 5 targets)
  double priority_alpha = 0.6;  // sampling probability ~ (priority + eps)^alpha
};

struct RunConfig {
  int iterations = 200;        // rollout + update cycles
  int checkpoint_every = 10;   // iterations between checkpoints (atomic; resume with --resume)
  int threads = 2;             // LibTorch intra-op threads (set explicitly: Debian's default is 1)
  double test_fraction = 0.3;  // images held out (split by image, deterministic)
  uint64_t split_seed = 0;
  int eval_every = 10;         // iterations between held-out evaluations (0: never)
  int eval_episodes = 32;      // held-out episodes per evaluation
  int eval_steps = 20;         // steps per held-out episode (paper: saturates after 15-20)
  BoxSource eval_box = BoxSource::kTarget;  // held-out box channel: the target mask's box (a 2D
                               // detection), or "initial": the initial pose's (docs/training.md)
  int object = 0;              // object id to train on; 0: the dataset's first
  std::string split = "train"; // dataset split folder
  double min_visib = 0.5;
  uint64_t seed = 0;           // network init, environment and exploration
};

struct TrainConfig {
  EnvConfig env;  // num_envs, max_steps (paper: 50), state size, reward constants, actions
  InitNoiseConfig noise;  // initial poses = ground truth + this noise (paper: 15 deg, (20, 20, 50) mm)
  // Training episodes only: each scales the noise's sds by u ~ U[train_noise_min_scale, 1]
  // (EpisodeSource::noisy_ground_truth). 1: the paper's noise throughout. Held-out episodes
  // always use the full noise.
  double train_noise_min_scale = 1.0;
  NetworkConfig network;
  PpoConfig ppo;
  VtraceConfig vtrace;
  RunConfig run;
};

// The defaults for a 2-core CPU: the light network at a 64x48 state, 16 environments, the
// reward's continuous f and r_C as a difference, lr 3e-4 and gamma = lambda = 0.9 (config.cpp
// says why).
TrainConfig default_train_config();
// Reads a TOML file over the defaults. Throws std::invalid_argument naming the file, the key and
// the problem (unknown key, wrong type, out-of-range value).
TrainConfig load_train_config(const std::filesystem::path& path);
// The same from TOML text; `source` names it in messages.
TrainConfig parse_train_config(const std::string& text, const std::string& source);
// The configuration as TOML (every key), written beside each run for reproducibility.
std::string to_toml(const TrainConfig& config);
// Checks ranges; throws std::invalid_argument naming the key.
void validate(const TrainConfig& config);

}  // namespace posefree
