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

// What the search maximises.
enum class SearchScore {
  // The environment's reward (IoU difference, centring, goal): for whole silhouettes.
  kReward,
  // For a visible-part mask (a segmentation's), where the object may be hidden by things no mask
  // shows: the fraction of the target covered, less outside_weight x the rendered pixels outside
  // the target and its ignore region, per target pixel:
  //   (|R & T| - outside_weight |R \ (T | I)|) / |T|.
  // A visible part lies inside its object's silhouette, so missing target pixels cost fully;
  // pixels beyond it may be hidden by something undetected, so they cost less. The IoU against a
  // partial mask rewards shrinking into it instead (docs/refining_your_data.md has the measure).
  kVisibleCoverage,
};

// The score of a mask's statistics under `score` (kReward: the IoU, which the reward grows).
double search_score(const MaskStats& stats, SearchScore score, double outside_weight);

struct StartPrior {
  double per_degree = 0;     // per degree of rotation from the start
  double per_pixel = 0;      // per pixel the origin's projection moved
  double per_depth_percent = 0;  // per percent of depth change (|ln(z / z_start)| x 100)
  // The prior's cost of `pose` (K: the full image's camera).
  double cost(const Pose& pose, const Pose& start, const Intrinsics& K) const;
};

struct SearchConfig {
  int steps = 30;      // at most this many steps per episode
  bool joint = true;   // 13 x 13 = 169 (rotation, translation) pairs; false: the 25 single ops
  DiscreteActionConfig actions;
  // The search ranks candidates by this reward. The printed f drops from 0.5 to 0.05 at IoU 0.5,
  // so a greedy search could never cross 0.5 upwards: the continuous variant is the default here.
  RewardConfig reward{.continuous_f = true};
  ScorerConfig frame;
  SearchScore score = SearchScore::kReward;
  // kVisibleCoverage's weight of rendered pixels outside the target (with Mask R-CNN's masks on
  // LM-O, 0.1 made real estimates least worse of 0.1, 0.2 and 0.5: docs/refining_your_data.md).
  double outside_weight = 0.1;
  // A prior that keeps a pose near its start unless the mask's evidence is strong: the search
  // maximises the score less these costs of the pose's distance from its start (0: none).
  StartPrior prior;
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
  // What the search maximised, at the start and at the result: search_score less the prior's cost.
  double score_initial = 0, score = 0;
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
