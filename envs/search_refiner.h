// The batched search refiner: a greedy policy that, at every step of every episode, scores all
// candidate discrete actions by the environment's reward and takes the best, until no action
// improves on standing still. All candidates of all episodes go to the device together
// (169 joint actions x episodes: thousands of hypotheses per step, in as few submissions as the
// device allows), so it shows what the reward and the action set can reach with a target mask,
// and refines poses wherever masks are available (ground truth, a segmentation network).
#pragma once

#include <functional>
#include <span>
#include <vector>

#include "envs/mask_scorer.h"
#include "envs/pose_update.h"
#include "envs/reward.h"

namespace posefree {

struct SearchConfig {
  int steps = 30;      // at most this many steps per episode
  bool joint = true;   // 13 x 13 = 169 (rotation, translation) pairs; false: the 25 single ops
  DiscreteActionConfig actions;
  // The search ranks candidates by this reward. The printed f drops from 0.5 to 0.05 at IoU 0.5,
  // so a greedy search could never cross 0.5 upwards: the continuous variant is the default here.
  RewardConfig reward{.continuous_f = true};
  ScorerConfig frame;
};

// One pose to refine: its target (as for the environment: rendered from a pose or a mask, drawn
// with mesh `target.mesh` of the refiner's meshes; the slot is assigned by the refiner) and its
// starting pose.
struct SearchEpisode {
  TargetRequest target;
  Pose initial;
};

struct SearchResult {
  Pose pose;                     // refined
  double iou_initial = 0, iou = 0;  // in the reward frame
  int steps = 0;                 // steps that moved the pose
  std::vector<Pose> trajectory;  // pose after step 0 (the initial), 1, ... config.steps
  int64_t renders = 0;           // poses of this episode rendered (its test-time cost)
};

// Progress callback: (step, steps, episodes still moving).
using SearchProgress = std::function<void(int, int, int)>;

// Refines all episodes together, whatever their objects: every step's candidates of every
// episode go to the device as one batch over one mesh table (`meshes`). Throws like MaskScorer
// for bad targets, poses or mesh indices.
std::vector<SearchResult> refine_by_search(vulkan::Context& ctx, std::span<const Mesh> meshes,
                                           std::span<const SearchEpisode> episodes,
                                           const SearchConfig& config,
                                           const SearchProgress& progress = {});

}  // namespace posefree
