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
#include <memory>
#include <string>
#include <vector>

#include "envs/bop_dataset.h"
#include "train/config.h"
#include "train/distributed_config.h"
#include "train/iteration_metrics.h"

namespace posefree {

class Trainer {
 public:
  // Trains one policy on config.run.objects of `dataset` together (all with a mesh when empty;
  // its images split by config.run.test_fraction and validation_fraction, the held-out part for
  // evaluation only).
  // Writes into `run_dir`. With distributed.world_size > 1 this is one rank of a data-parallel
  // run (docs/distributed.md): it meets the other ranks first; each has its own environments
  // and seeds, all take the same averaged steps, and rank 0 alone writes into run_dir (which
  // every rank must be able to read, for --resume).
  Trainer(vulkan::Context& ctx, const BopDataset& dataset, const TrainConfig& config,
          const std::filesystem::path& run_dir, const DistributedConfig& distributed = {});
  ~Trainer();

  // Runs iterations up to config.run.iterations, from the checkpoint in run_dir when `resume`.
  // Logs RUN/metrics.jsonl, writes RUN/checkpoint.pt (atomically), RUN/policy.pt and
  // RUN/config.toml; with a validation block (run.validation_fraction), also RUN/best_policy.pt
  // at every evaluation better than all before, and it stops early after run.patience
  // evaluations without one.
  void train(bool resume, const std::function<void(const IterationMetrics&)>& on_iteration = {});
  // One iteration (rollout + updates), for benchmarks and tests.
  IterationMetrics iterate();
  // The evaluation alone (greedy policy from noisy starts, box channel from run.eval_box) of the
  // validation block, or of the held-out images where the run has none, filling the heldout
  // fields and eval_set; also writes both pose sets as BOP results, RUN/validation_initial.csv
  // and RUN/validation_refined.csv (without a validation block: RUN/heldout_*.csv), for
  // posefree eval.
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
