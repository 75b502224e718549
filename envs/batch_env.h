// The pose-refinement MDP of PFRL (docs/environment.md) over B episodes at once, in the style
// of a Gymnasium vector environment with next-step autoreset:
//
//   env.reset(seed);                    // every episode starts; observations() is ready
//   loop: env.step(actions);            // rewards(), terminated(), truncated(), infos()
//
// An episode that terminates (IoU >= IoU_thr after the step) or is truncated (max_steps taken)
// keeps its final observation for that step; the next step() ignores its action and resets it
// (info.reset = true, reward 0, both flags false). So a trainer can bootstrap truncated episodes
// from their real final observation.
//
// Per step, on the device: every episode's current pose is rendered into its fixed reward frame
// and reduced against its target (envs/mask_scorer.h); then rendered straight into its zoom
// window and composed with the observed image and box into the 8-channel state
// (envs/observation.h). Only the stats and the state batch reach the host.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "envs/bop_dataset.h"
#include "envs/episode_source.h"
#include "envs/image_cache.h"
#include "envs/mask_scorer.h"
#include "envs/object_meshes.h"
#include "envs/observation.h"
#include "envs/pose_update.h"
#include "envs/reward.h"
#include "envs/zoom.h"

namespace posefree {

// What an episode's target mask is.
enum class TargetSource {
  kRender,     // rendered from the ground-truth pose (the full silhouette)
  kMaskVisib,  // the dataset's mask_visib file (the visible part)
  kMask,       // the dataset's mask file (the full silhouette, as the dataset drew it)
};
TargetSource parse_target_source(const std::string& name);  // "render" | "mask_visib" | "mask"
std::string to_string(TargetSource source);

// An annotation's target mask file for `source` (mask_visib or mask); std::invalid_argument
// naming the instance, and what to do, when it has none.
const std::filesystem::path& target_mask_file(const BopAnnotation& a, TargetSource source);
// How messages name an annotation's target: "scene S image I object O", and the file if any.
std::string target_name(const BopAnnotation& a, const std::filesystem::path& file = {});

// What the state's box channel shows.
enum class BoxSource {
  kTarget,   // the target mask's box: training (the paper's), or a 2D detection at test time
  kInitial,  // the box of the object rendered at the episode's initial pose (the paper's test time)
  // The annotation's bbox_visib (scene_gt_info.json): the box of the part that is seen, as a
  // detector of visible parts gives it, whatever the target (a policy for a segmentation's
  // detections, trained against whole silhouettes rendered from the ground truth). An episode
  // with a given target (EpisodeStart::given) shows its mask's box.
  kVisible,
};
BoxSource parse_box_source(const std::string& name);  // "target" | "initial" | "visible"
std::string to_string(BoxSource source);

// Which discrete actions the environment scores from every episode's current state, beside the
// step (the action values of a mask-search teacher: BatchEnv::action_scores()).
enum class ActionScores {
  kNone,
  kSingle,  // 13 + 13: each rotation op with the translation no-op, each translation op alone
  kJoint,   // 13 x 13: every (rotation, translation) pair
};
ActionScores parse_action_scores(const std::string& name);  // "none" | "single" | "joint"
std::string to_string(ActionScores scores);
// Scores per episode: 0, 26 or 169. Row layout (BatchEnv::action_scores()):
//   kSingle: [r] = reward of {r, 0} for r in [0, 13), [13 + t] = reward of {0, t};
//   kJoint:  [13 r + t] = reward of {r, t}.
int action_score_count(ActionScores scores);

struct EnvConfig {
  int num_envs = 64;   // B: episodes stepped together
  int max_steps = 50;  // truncation: steps per episode (paper: 50 in training)
  uint64_t seed = 0;
  // The global index of slot 0: slot i's episodes draw from stream mix_seed(seed, first_slot + i).
  // A data-parallel rank's environments are slots [rank B, (rank + 1) B) of one batch of
  // world_size x B, so that N ranks' episodes are those of one process with N times the batch.
  int64_t first_slot = 0;
  ObservationConfig observation;  // state size, and what its target channel shows
  ScorerConfig frame;             // reward frame: raster size and scale
  ZoomConfig zoom;
  DiscreteActionConfig discrete;
  RewardConfig reward;
  TargetSource target = TargetSource::kRender;
  BoxSource box = BoxSource::kTarget;  // with TargetChannel::kBox
  // A detector's errors in the box channel: each episode draws, once, an offset for each of its
  // box's four edges, normal with this standard deviation as a fraction of the box's width (left,
  // right) or height (top, bottom). 0: the box as its source gives it (and nothing is drawn).
  double box_jitter = 0;
  // After every reset() and step(), also score these discrete actions from each episode's
  // current state (action_scores()), in the same submission as the step's own scoring: 24 or
  // 168 more reward-frame hypotheses per episode (the no-op needs no render). The teacher of
  // renderer-labelled training and the per-head baselines of PPO (train/config.h).
  ActionScores action_scores = ActionScores::kNone;
  // Score them at every k-th state of each episode only: slot s's episode at its step n when
  // (n + first_slot + s) % k == 0, so that each step scores about B / k episodes and the
  // others' rows are not valid. 1: every state. The teacher's cost falls k-fold; its labels are
  // those of every state it does score (`[imitation] label_every`, docs/training.md).
  int action_scores_every = 1;
};

struct DiscreteAction {
  int rotation = 0;     // [0, 13), table in envs/pose_update.h
  int translation = 0;  // [0, 13)
};

struct ContinuousAction {
  glm::dvec4 quaternion{1, 0, 0, 0};  // (w, x, y, z), normalised by the update
  glm::dvec3 translation{0.0};        // (du px, dv px, v_z), envs/pose_update.h
};

// What happened to one episode in the last reset() or step().
struct StepInfo {
  RewardTerms reward;       // every term, unweighted, and the weighted total
  double iou = 0;           // after the step, in the episode's reward frame
  double iou_before = 0;    // before the step
  double centre_distance_px = -1;  // rendered vs target centroid after the step; -1: empty render
  bool clipped = false;     // the render touched the frame border: iou is an upper bound
  int steps = 0;            // steps taken in this episode so far
  bool reset = false;       // this call started the episode (action ignored, reward 0)
  bool active = true;       // false once a fixed episode list ran out: the slot idles
  uint64_t episode = 0;     // episodes started in this slot before this one
};

// Where the time of the steps so far went (seconds).
struct EnvTimings {
  double render = 0;       // reward-frame rasterisation (device time)
  double reductions = 0;   // reward-frame reductions (device time)
  double observation = 0;  // zoomed state: render, export and composition (wall time)
  double state_render = 0;       // of which the state's render (device time)
  double state_composition = 0;  // and its composition: observed RGB, target, shading (device)
  double total = 0;        // wall time of step() and reset() calls
  int64_t steps = 0;       // step() calls
  double other() const { return total - render - reductions - observation; }
};

class BatchEnv {
 public:
  // `meshes`: what to draw for each object the source's episodes can be of (e.g. LODs of the
  // dataset's models, load_object_meshes()); episodes of different objects share every batch and
  // every submission. Every image the source can name must have the dataset's first image's
  // size. An episode of an object without a mesh throws std::invalid_argument naming it.
  BatchEnv(vulkan::Context& ctx, const BopDataset& dataset, const ObjectMeshes& meshes,
           EpisodeSource source, const EnvConfig& config);
  // One mesh drawn for every episode, whatever its object.
  BatchEnv(vulkan::Context& ctx, const BopDataset& dataset, const Mesh& mesh, EpisodeSource source,
           const EnvConfig& config);
  ~BatchEnv();

  // Starts every episode (seeding the per-episode generators when a seed is given).
  void reset(std::optional<uint64_t> seed = std::nullopt);
  // One step of every episode. Throws std::invalid_argument for the wrong number of actions, an
  // action index outside [0, 13) or a non-finite continuous action (naming the episode).
  void step(std::span<const DiscreteAction> actions);
  void step(std::span<const ContinuousAction> actions);

  int num_envs() const { return config_.num_envs; }
  const EnvConfig& config() const { return config_; }
  // The state batch, [B][H][W][8] uint8 (NHWC; channels in envs/observation.h); device memory.
  std::span<const uint8_t> observations() const;
  // With config.observation.target_crops: [B][H][W] uint8, each episode's target mask over its
  // state's pixels (envs/observation.h), beside observations(). Empty without.
  std::span<const uint8_t> target_crops() const;
  std::span<const float> rewards() const { return rewards_; }
  std::span<const uint8_t> terminated() const { return terminated_; }
  std::span<const uint8_t> truncated() const { return truncated_; }
  std::span<const StepInfo> infos() const { return infos_; }
  // With config.action_scores: [B][action_score_count()] rewards, row i what each discrete
  // action would pay if the next step() took it in episode i (its reward, goal term included,
  // from the current state: the one observations() shows), exactly as step() would compute it.
  // Rows of episodes that will not take the next action (ended by this call, or idle) are zero
  // and not valid. Empty with ActionScores::kNone.
  std::span<const float> action_scores() const { return action_scores_; }
  std::span<const uint8_t> action_scores_valid() const { return action_scores_valid_; }
  // Changes which actions are scored from the next reset() or step() on (e.g. off for a
  // training phase that does not need them).
  void set_action_scores(ActionScores scores);
  // With config.action_scores_every > 1: also score the next state of each episode whose flag is
  // set (the state the next reset() or step() leaves it in), whatever the pattern says. Used
  // once. DAgger's teacher acts from its scores, so the rollout asks for the steps it will lead.
  void request_action_scores(std::span<const uint8_t> slots);
  // The current pose of episode i (object-to-camera, mm), its start and its target annotation.
  const Pose& pose(int i) const;
  const EpisodeStart& start(int i) const;
  const TargetFrame& target(int i) const;
  bool all_idle() const;  // every slot idles (a fixed list ran out and its episodes ended)
  const EnvTimings& timings() const { return timings_; }

 private:
  struct Episode;
  template <typename Action, typename Update>
  void step_impl(std::span<const Action> actions, Update&& update);
  void begin_episodes(std::span<const int> slots);
  // Scores every active episode, computes the rewards of those that stepped (not in `started`)
  // and renders every active episode's state.
  void finish_step(std::span<const int> started);
  void render_states(std::span<const int> slots);
  // Rows of action_scores() for the `scored` episodes from their candidates' scores (in order).
  void fill_action_scores(std::span<const int> scored, std::span<const std::pair<int, int>> candidates,
                          std::span<const FrameScore> scores);

  vulkan::Context& ctx_;
  const BopDataset& dataset_;
  EnvConfig config_;
  EpisodeSource source_;
  int image_width_ = 0, image_height_ = 0;
  std::map<int, int> mesh_of_object_;  // obj_id -> mesh table entry; empty: entry 0 for all
  std::unique_ptr<GpuMeshTable> meshes_;
  std::unique_ptr<MaskScorer> scorer_;
  std::unique_ptr<ObservationRenderer> observation_;
  ImageCache images_;
  std::vector<Episode> episodes_;
  std::vector<float> rewards_;
  std::vector<uint8_t> terminated_, truncated_;
  std::vector<StepInfo> infos_;
  std::vector<float> action_scores_;
  std::vector<uint8_t> action_scores_valid_;
  std::vector<uint8_t> scores_requested_;  // request_action_scores(), for the next finish_step()
  EnvTimings timings_;
};

}  // namespace posefree
