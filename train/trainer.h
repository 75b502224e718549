// Training runs: renderer-labelled imitation of the mask-search teacher (optional, first), then
// PPO on fresh rollouts of the batched environment plus off-policy value updates with n-step
// V-trace targets from a priority replay buffer (PFRL's composite optimisation). This header does
// not include LibTorch.
//
// One iteration:
//   1. rollout (train/rollout.h): env.reset(seed of the iteration), then ppo.rollout_steps steps
//      of all B episodes (policy inference without autograd, directly on the environment's state
//      batch; in the imitation phase the environment also scores the teacher's actions from every
//      state, and the teacher takes some of the steps);
//   2. the update (train/updates.h): the imitation update on the stored rollouts' labelled
//      states, or GAE advantages and ppo.epochs passes of minibatch PPO updates;
//   3. the rollout enters the store (train/rollout_store.h: segments of vtrace.n_steps in the
//      priority replay); in the PPO phase, one value-only update with V-trace targets for every
//      vtrace.on_off_ratio PPO minibatch updates (the imitation update fits the value itself).
// Because every iteration starts from env.reset(seed, iteration), a resumed run repeats what the
// uninterrupted run would have done (the store restarts empty on resume: its observations are
// hundreds of MB, so the first off-policy and imitation updates after a resume draw from fewer
// rollouts).
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "envs/bop_dataset.h"
#include "train/config.h"
#include "train/distributed_config.h"

namespace posefree {

// Greedy refinement of the held-out instances from noisy starts (accuracies in percent).
struct HeldOut {
  int n = 0;
  double iou = 0, proj2d_5px = 0, add_01d = 0;
  double iou_initial = 0, proj2d_5px_initial = 0, add_01d_initial = 0;
};

// What one iteration did (also a line of RUN/metrics.jsonl).
struct IterationMetrics {
  int iteration = 0;
  std::string phase;              // "imitation" or "ppo"
  int world_size = 1;             // ranks of the run (docs/distributed.md)
  int64_t samples = 0;            // valid environment steps so far, all ranks
  double samples_per_s = 0;       // of this iteration, rollout and updates together, all ranks
  double replica_max_abs_diff = 0;  // largest difference of a parameter between ranks: 0
  double elapsed_s = 0;           // wall time of the run so far, evaluations and resumes included
  double rollout_s = 0, update_s = 0;
  double communication_s = 0;     // this rank's time in collectives (gradient averages, agreements, checks)
  int episodes = 0;               // episodes that ended in this rollout
  double episode_return = 0;      // mean return of those
  double final_iou = 0;           // mean IoU at their end
  double goal_rate = 0;           // share that reached IoU_thr
  double mean_iou = 0;            // mean IoU over all valid steps of the rollout
  double teacher_steps = 0;       // share of valid steps the teacher took (imitation)
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
  int ppo_updates = 0;  // minibatch steps taken (fewer than epochs x minibatches after a KL stop)
  // Imitation (train/losses.h): the loss, each head's KL to the teacher and the share of states
  // where the policy's most likely op is one the teacher rates best.
  double imitation_loss = 0, kl_rotation = 0, kl_translation = 0;
  double agreement_rotation = 0, agreement_translation = 0;
  double mask_loss = 0;  // network.mask_head's loss (imitation phase)
  int imitation_updates = 0;
  double vtrace_value_loss = 0, vtrace_rho = 0, vtrace_rho_clipped = 0, vtrace_target = 0;
  int vtrace_updates = 0;
  double final_rotation_deg = 0, final_proj2d_px = 0;  // of ended episodes; logging only
  // Held-out evaluation (when run this iteration): all instances, and per object.
  bool evaluated = false;
  bool last = false;  // the run's last iteration: run.iterations reached or run.minutes spent
  HeldOut heldout;
  std::map<int, HeldOut> heldout_objects;
};

class Trainer {
 public:
  // Trains one policy on config.run.objects of `dataset` together (all with a mesh when empty;
  // its images split by config.run.test_fraction, the held-out part for evaluation only).
  // Writes into `run_dir`. With distributed.world_size > 1 this is one rank of a data-parallel
  // run (docs/distributed.md): it meets the other ranks first; each has its own environments
  // and seeds, all take the same averaged steps, and rank 0 alone writes into run_dir (which
  // every rank must be able to read, for --resume).
  Trainer(vulkan::Context& ctx, const BopDataset& dataset, const TrainConfig& config,
          const std::filesystem::path& run_dir, const DistributedConfig& distributed = {});
  ~Trainer();

  // Runs iterations up to config.run.iterations, from the checkpoint in run_dir when `resume`.
  // Logs RUN/metrics.jsonl, writes RUN/checkpoint.pt (atomically) and RUN/config.toml.
  void train(bool resume, const std::function<void(const IterationMetrics&)>& on_iteration = {});
  // One iteration (rollout + updates), for benchmarks and tests.
  IterationMetrics iterate();
  // The held-out evaluation alone (greedy policy from noisy starts, box channel from
  // run.eval_box), filling the heldout fields; also writes both pose sets as BOP results,
  // RUN/heldout_initial.csv and RUN/heldout_refined.csv, for posefree eval.
  void evaluate(IterationMetrics& metrics);

  void save_checkpoint(const std::filesystem::path& path) const;
  // The network and configuration alone (train/checkpoint.h, write_policy): RUN/policy.pt.
  void save_policy(const std::filesystem::path& path) const;
  void load_checkpoint(const std::filesystem::path& path);
  int iteration() const;
  // Every parameter, flattened (tests compare runs with it).
  std::vector<float> parameters() const;

  // Time split of the iterations so far (seconds): environment steps, policy inference, PPO,
  // imitation and off-policy updates.
  struct Timings {
    double env = 0, inference = 0, ppo = 0, imitation = 0, vtrace = 0;
    double communication = 0;  // in the collectives of data-parallel training (part of the updates)
    int64_t rollout_samples = 0, update_samples = 0;
  };
  const Timings& timings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace posefree
