// Training runs: PPO on fresh rollouts of the batched environment plus off-policy value updates
// with n-step V-trace targets from a priority replay buffer (PFRL's composite optimisation), and
// refinement with a trained policy. This header does not include LibTorch.
//
// One iteration:
//   1. rollout: env.reset(seed of the iteration), then ppo.rollout_steps steps of all B episodes
//      (policy inference without autograd, directly on the environment's state batch);
//   2. GAE advantages; ppo.epochs passes of minibatch PPO updates over the valid steps;
//   3. the rollout enters the replay buffer (segments of vtrace.n_steps, priority = mean |GAE
//      advantage| of the segment, then |v_s - V(s)| after each use); one value-only update with
//      V-trace targets for every vtrace.on_off_ratio PPO updates.
// Because every iteration starts from env.reset(seed, iteration), a resumed run repeats exactly
// what the uninterrupted run would have done (the replay buffer restarts empty on resume: its
// observations are hundreds of MB, so with replay_rollouts > 1 the first off-policy updates after
// a resume draw from fewer rollouts).
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <vector>

#include "envs/bop_dataset.h"
#include "envs/search_refiner.h"
#include "train/config.h"

namespace posefree {

// What one iteration did (also a line of RUN/metrics.jsonl).
struct IterationMetrics {
  int iteration = 0;
  int64_t samples = 0;            // valid environment steps so far
  double samples_per_s = 0;       // of this iteration, rollout and updates together
  double rollout_s = 0, update_s = 0;
  int episodes = 0;               // episodes that ended in this rollout
  double episode_return = 0;      // mean return of those
  double final_iou = 0;           // mean IoU at their end
  double goal_rate = 0;           // share that reached IoU_thr
  double mean_iou = 0;            // mean IoU over all valid steps of the rollout
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
  int ppo_updates = 0;  // minibatch steps taken (fewer than epochs x minibatches after a KL stop)
  double vtrace_value_loss = 0, vtrace_rho = 0, vtrace_rho_clipped = 0, vtrace_target = 0;
  int vtrace_updates = 0;
  double final_rotation_deg = 0, final_proj2d_px = 0;  // of ended episodes; logging only
  // Held-out evaluation (when run this iteration): accuracies in percent.
  bool evaluated = false;
  double heldout_iou = 0, heldout_proj2d_5px = 0, heldout_add_01d = 0;
  double heldout_iou_initial = 0, heldout_proj2d_5px_initial = 0, heldout_add_01d_initial = 0;
};

class Trainer {
 public:
  // Trains on `config.run.object` of `dataset` (its images split by config.run.test_fraction;
  // the held-out part is for evaluation only). Writes into `run_dir`.
  Trainer(vulkan::Context& ctx, const BopDataset& dataset, const TrainConfig& config,
          const std::filesystem::path& run_dir);
  ~Trainer();

  // Runs iterations up to config.run.iterations, from the checkpoint in run_dir when `resume`.
  // Logs RUN/metrics.jsonl, writes RUN/checkpoint.pt (atomically) and RUN/curves.png.
  void train(bool resume, const std::function<void(const IterationMetrics&)>& on_iteration = {});
  // One iteration (rollout + updates), for benchmarks and tests.
  IterationMetrics iterate();
  // The held-out evaluation alone (greedy policy from noisy starts, box channel from
  // run.eval_box), filling the heldout_ fields; also writes both pose sets as BOP results,
  // RUN/heldout_initial.csv and RUN/heldout_refined.csv, for posefree eval.
  void evaluate(IterationMetrics& metrics);

  void save_checkpoint(const std::filesystem::path& path) const;
  void load_checkpoint(const std::filesystem::path& path);
  int iteration() const;
  // Every parameter, flattened (tests compare runs with it).
  std::vector<float> parameters() const;

  // Time split of the iterations so far (seconds): environment steps, policy inference, PPO
  // updates, off-policy updates.
  struct Timings {
    double env = 0, inference = 0, ppo = 0, vtrace = 0;
    int64_t rollout_samples = 0, update_samples = 0;
  };
  const Timings& timings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Refines `starts` (one object) with the greedy policy of a checkpoint for `steps` steps (fewer
// when an episode reaches IoU_thr against its `target` mask); the same result shape as the
// search refiner (iou = final IoU in the reward frame). The state's box channel comes from `box`:
// the target mask's box (a 2D detection) or the initial pose's (the paper's test time); a
// checkpoint trained with the mask target channel refuses kInitial (its state has no box).
std::vector<SearchResult> refine_with_policy(vulkan::Context& ctx, const BopDataset& dataset,
                                             std::span<const EpisodeStart> starts,
                                             const std::filesystem::path& checkpoint, int steps,
                                             TargetSource target, BoxSource box,
                                             const std::function<void(int, int)>& progress = {});

}  // namespace posefree
