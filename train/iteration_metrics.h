// What one training iteration did: the trainer fills it, RUN/metrics.jsonl logs it
// (train/metrics_log.h), `posefree train` prints and plots it. Plain data, no LibTorch.
#pragma once

#include <cstdint>
#include <map>
#include <string>

namespace posefree {

// Greedy refinement of the held-out instances from noisy starts (accuracies in percent).
struct HeldOut {
  int n = 0;
  double iou = 0, proj2d_5px = 0, add_01d = 0;
  double iou_initial = 0, proj2d_5px_initial = 0, add_01d_initial = 0;
};

// What a run chooses its policy by on the validation block: ADD@0.1d + Proj.2D@5px (percent points).
inline double validation_score(const HeldOut& h) { return h.add_01d + h.proj2d_5px; }

// The validation evaluations of a run so far, for best_policy.pt and early stopping.
struct ValidationProgress {
  double best_score = -1;  // validation_score of the best evaluation; -1: none yet
  int best_iteration = 0;
  int since_best = 0;      // evaluations after the best one, once it beats its starts
  // Takes an evaluation; true when it is better than every one before (the first is). The count
  // of evaluations since the best starts only once the best refines the starts beyond where they
  // were: a run whose policy has not learnt anything yet has nothing to stop at.
  bool add(const HeldOut& h, int iteration) {
    if (validation_score(h) > best_score) {
      best_score = validation_score(h), best_iteration = iteration, since_best = 0;
      return true;
    }
    if (best_score > h.add_01d_initial + h.proj2d_5px_initial) ++since_best;
    return false;
  }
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
  // The evaluation (when run this iteration) of the validation block, or of the held-out images
  // where the run has none (eval_set says which): all instances, and per object.
  bool evaluated = false;
  std::string eval_set;    // "validation" or "held-out"
  bool best = false;       // validation: the best evaluation so far (its policy is best_policy.pt)
  bool last = false;  // the run's last iteration: run.iterations reached or run.minutes spent
  HeldOut heldout;
  std::map<int, HeldOut> heldout_objects;
};

}  // namespace posefree
