// Every hyperparameter of a training run, in one place: each field's default is the shipped
// 2-core CPU configuration, and its comment gives the paper's value where the paper prints one
// and why a default differs from it (docs/training.md, "Decisions"). A run's
// configuration is a TOML file with the same names in the same tables; anything not in the file
// keeps its default, an unknown key is an error.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "envs/annotation_split.h"
#include "envs/batch_env.h"
#include "envs/pose_noise.h"

namespace posefree {

struct NetworkConfig {
  // "flownet": the paper's (FlowNet-S's first 10 convolutions); "light" (4 convolutions) and
  // "medium" (7, full-resolution first layers): for CPUs (train/policy.cpp)
  std::string backbone = "light";
  int hidden = 256;                // paper: 2 FC layers of 256 per branch
  bool discrete = true;            // paper's better mode: 13 + 13 categorical; false: Gaussian
  // An auxiliary head that predicts the target mask over the state (at a quarter of its size)
  // from the backbone's features, trained beside imitation with weight imitation.mask_coef. Its
  // label is the target mask the reward uses, so training stays pose-free; the policy never
  // reads it, so a box-state policy still needs only a box at test time. It makes a box-state
  // network learn to find the object's outline in the RGB channels (docs/training.md).
  bool mask_head = false;
  // A segmenter in the network (train/policy.h): a small fully convolutional net predicts the
  // target mask from the observed RGB and the box channel at the state's full size, and the
  // policy's backbone reads that prediction as a ninth channel beside the eight of the state, so
  // a box-state policy compares a silhouette with the render as the mask-state policies do. It
  // is trained like mask_head (imitation.mask_coef, the environment's target crops as labels:
  // pose-free) and needs only the box state at test time. At most one of the two.
  bool segmenter = false;
  // Whether the network has a mask output trained on the target crops (mask_head or segmenter).
  bool predicts_mask() const { return mask_head || segmenter; }
};

struct PpoConfig {
  // The paper prints lr 1e-4 and neither gamma nor lambda. With 0.99 / 0.95 and 1e-4 the LM-O
  // ape run did not learn in 50 minutes; with 0.9 / 0.9 and 3e-4 it passed IoU 0.6 within 30
  // iterations: refinement is nearly greedy, so a short horizon costs little and cuts variance.
  double lr = 3e-4;            // Adam (paper: 1e-4)
  // An exponential moving average of the weights, updated after every minibatch step of every
  // update with this decay (train/weight_average.h); 0: none. The rollouts use the live weights;
  // the held-out evaluation and RUN/policy.pt use the average. 0.995 averages over about the
  // last 200 steps.
  double weights_ema = 0;
  double gamma = 0.9;          // discount (paper: not printed)
  double gae_lambda = 0.9;     // GAE lambda for the advantages (paper: not printed)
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
  // versa), read from the environment's single-op action scores of the state before the step: a
  // baseline that does not depend on the head's own action, so the gradient stays unbiased while
  // the other head's share of the reward stops being noise to it. false: the paper's one joint
  // surrogate.
  bool head_baselines = false;
};

struct VtraceConfig {
  int n_steps = 5;            // n of the n-step V-trace targets
  double rho_bar = 1.0;       // importance-weight truncation of the TD terms (rho_bar >= c_bar)
  double c_bar = 1.0;         // truncation of the trace coefficients
  int on_off_ratio = 4;       // paper: 4 on-policy updates to 1 off-policy value update
  int replay_rollouts = 8;    // rollouts kept (the replay of V-trace and the aggregate of imitation)
  int batch = 64;             // segments per off-policy update (n + 1 states each: 64 x 5 targets)
  double priority_alpha = 0.6;  // sampling probability ~ (priority + eps)^alpha
};

// Renderer-labelled training (docs/training.md, "Renderer-labelled training"): for the first
// `iterations` iterations the policy imitates the mask-search teacher on the states it visits
// (DAgger): the environment scores the teacher's actions from every visited state against the
// target mask (BatchEnv::action_scores(), no pose label), and each head is trained towards the
// teacher's distribution. Then PPO + V-trace fine-tune that policy, as in the paper.
struct ImitationConfig {
  int iterations = 0;  // imitation iterations before PPO; 0: the paper's PPO from the start
  // Which actions the teacher scores per state: "single" (12 + 12 renders; each head's values
  // with the other head's no-op) or "joint" (168 renders; each head's value of an op is the
  // best it reaches with any op of the other head).
  ActionScores teacher = ActionScores::kSingle;
  double temperature = 0;  // teacher distribution softmax(q / temperature); 0: uniform over its argmax
  // With the joint teacher: value each head's ops beside the student's own greedy op of the other
  // head instead of beside the other head's best op (train/teacher.h; docs/training.md).
  bool condition_on_student = false;
  // A head whose best op gains less than this (in reward) over its no-op is labelled with the
  // no-op, and the teacher's own op is the no-op too: where an op barely matters its argmax is
  // noise, and a student that learns it drifts (the rotation head, most: docs/training.md).
  double noop_margin = 0;
  // DAgger's mixing: the share of steps on which the teacher's own action is taken instead of
  // the student's sample, from teacher_start at iteration 1 linearly to teacher_end at
  // teacher_iterations (and teacher_end after). Early steps led by the teacher reach the states
  // near the optimum that the student must learn to be precise in.
  double teacher_start = 0.5;
  double teacher_end = 0.0;
  int teacher_iterations = 0;  // 0: teacher_end from the start
  // The teacher scores every label_every-th state of each episode (staggered over the
  // environments: EnvConfig::action_scores_every) and the states it leads (DAgger's share, which
  // stays that of all steps): its renders, and the update's minibatches, which scale with the new
  // labels, fall by up to that factor, while the rollouts visit as many states. 1: every state
  // (docs/training.md, "Labelling every k-th state").
  int label_every = 1;
  int epochs = 2;     // minibatch samples per iteration, in multiples of the new rollout's
  int batch = 256;    // samples per minibatch, drawn from all stored rollouts (DAgger's aggregate)
  double ppo_coef = 0;  // weight of the imitation loss kept in PPO's loss after the phase (0: none)
  double mask_coef = 1.0;  // weight of network.mask_head's loss in the imitation update
};

struct RunConfig {
  int iterations = 200;        // rollout + update cycles
  double minutes = 0;          // wall-time budget of the run (resumed time included): it stops after
                               // the iteration that reaches it, evaluated and checkpointed; 0: none
  int checkpoint_every = 10;   // iterations between checkpoints (atomic; resume with --resume)
  int threads = 2;             // LibTorch intra-op threads (set explicitly: Debian's default is 1)
  // Held-out images (envs/annotation_split.h): by default the last test_fraction of each
  // scene's images in image order, after a gap of holdout_gap of them used for neither;
  // "hashed" scatters them by a hash of split_seed (neighbouring frames then leak).
  double test_fraction = 0.3;
  Holdout holdout = Holdout::kBlock;
  double holdout_gap = 0.05;
  uint64_t split_seed = 0;     // "hashed" only
  // Images set aside to choose the run's policy (envs/annotation_split.h): with a share here,
  // the evaluations run on them instead of the held-out images, RUN/best_policy.pt keeps the
  // policy of the best one (ADD@0.1d + Proj.2D@5px), and the held-out images are never looked
  // at during the run. 0: none; the evaluations are of the held-out images.
  double validation_fraction = 0;
  int patience = 0;            // evaluations without a better validation score before the run
                               // stops (early stopping; needs a validation block); 0: never
  int eval_every = 10;         // iterations between evaluations (0: never)
  int eval_episodes = 32;      // evaluated instances per evaluation (per object)
  int eval_repeats = 1;        // noisy starts per held-out instance (seeds 99, 100, ...): more, steadier figures
  int eval_steps = 20;         // steps per held-out episode (paper: saturates after 15-20)
  BoxSource eval_box = BoxSource::kTarget;  // held-out box channel: the target mask's box (a 2D
                               // detection), "initial": the initial pose's, or "visible": the
                               // visible part's (docs/training.md)
  std::vector<int> objects;    // object ids trained together (one class-agnostic policy); empty: all
  // More training data beside the dataset's own training frames: BOP datasets as "DIR" or
  // "DIR:SPLIT" (split "train" when not given), e.g. posefree synth's images of the same
  // objects; all their images are for training (none is held out). Their scene ids must differ
  // from the dataset's. Each training episode comes from them with probability extra_share.
  std::vector<std::string> extra_datasets;
  double extra_share = 0.5;
  std::string split = "train"; // dataset split folder
  double min_visib = 0.5;
  uint64_t seed = 0;           // network init, environment and exploration
};

// The environment of training: 16 episodes at a 64x48 state and a 128x96 reward frame (the light
// network's CPU budget), with the reward's continuous f and r_C as a difference (docs/training.md:
// the printed f pays a step from IoU 0.51 down to 0.49 and the paper's noise starts most episodes
// there; the printed r_C pays up to 1 a step, more than the goal is worth).
inline EnvConfig default_training_env() {
  EnvConfig e;
  e.num_envs = 16;
  e.observation = {.width = 64, .height = 48};
  e.frame = {.width = 128, .height = 96};
  e.reward.continuous_f = true;
  e.reward.centre_difference = true;
  return e;
}

struct TrainConfig {
  EnvConfig env = default_training_env();  // num_envs, max_steps (paper: 50), state, reward, actions
  InitNoiseConfig noise;  // initial poses = ground truth + this noise (paper: 15 deg, (20, 20, 50) mm)
  // Training episodes only: each scales the noise's sds by u ~ U[train_noise_min_scale, 1]
  // (EpisodeSource::noisy_ground_truth). 1: the paper's noise throughout. Held-out episodes
  // always use the full noise.
  double train_noise_min_scale = 1.0;
  NetworkConfig network;
  PpoConfig ppo;
  VtraceConfig vtrace;
  ImitationConfig imitation;
  RunConfig run;
};

// Reads a TOML file over the defaults. Throws std::invalid_argument naming the file, the key and
// the problem (unknown key, wrong type, out-of-range value).
TrainConfig load_train_config(const std::filesystem::path& path);
// The same from TOML text; `source` names it in messages.
TrainConfig parse_train_config(const std::string& text, const std::string& source);
// The same for a configuration a run stored (its checkpoint's): a key added to posefree after
// the run takes the value that reproduces what the run did, not today's default.
TrainConfig parse_stored_train_config(const std::string& text, const std::string& source);
// The configuration as TOML (every key), written beside each run for reproducibility.
std::string to_toml(const TrainConfig& config);
// Checks ranges; throws std::invalid_argument naming the key.
void validate(const TrainConfig& config);
// The share of rollout steps the teacher acts in at iteration `iteration` (1-based).
double teacher_share(const ImitationConfig& config, int iteration);

}  // namespace posefree
