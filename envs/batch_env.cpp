#include "envs/batch_env.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "engine/text.h"

namespace posefree {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// `box` with each edge moved by its offset times the box's extent, rounded to pixels; at least
// one pixel each way.
BoundingBox jittered(const BoundingBox& box, const std::array<double, 4>& offset) {
  const double x0 = box.x + offset[0] * box.width, y0 = box.y + offset[1] * box.height;
  const double x1 = box.x + box.width + offset[2] * box.width, y1 = box.y + box.height + offset[3] * box.height;
  const int left = int(std::lround(x0)), top = int(std::lround(y0));
  return {left, top, std::max(1, int(std::lround(x1)) - left), std::max(1, int(std::lround(y1)) - top)};
}

constexpr std::pair<TargetSource, const char*> kTargetSourceNames[] = {
    {TargetSource::kRender, "render"}, {TargetSource::kMaskVisib, "mask_visib"}, {TargetSource::kMask, "mask"}};
constexpr std::pair<BoxSource, const char*> kBoxSourceNames[] = {
    {BoxSource::kTarget, "target"}, {BoxSource::kInitial, "initial"}, {BoxSource::kVisible, "visible"}};
constexpr std::pair<ActionScores, const char*> kActionScoresNames[] = {
    {ActionScores::kNone, "none"}, {ActionScores::kSingle, "single"}, {ActionScores::kJoint, "joint"}};

}  // namespace

TargetSource parse_target_source(const std::string& name) {
  return parse_name(name, "target source", kTargetSourceNames);
}

const std::filesystem::path& target_mask_file(const BopAnnotation& a, TargetSource source) {
  const auto& path = source == TargetSource::kMaskVisib ? a.mask_visib : a.mask;
  if (source == TargetSource::kRender || path.empty())
    throw std::invalid_argument(fmt::format(
        "scene {} image {} object {} has no {} file: {}", a.scene_id, a.im_id, a.obj_id, to_string(source),
        a.has_ground_truth ? "render the targets from the ground truth (target render)"
                           : "no mask file's box overlaps its initial pose's box (docs/refining_your_data.md)"));
  return path;
}

std::string target_name(const BopAnnotation& a, const std::filesystem::path& file) {
  return fmt::format("scene {} image {} object {}{}", a.scene_id, a.im_id, a.obj_id,
                     file.empty() ? "" : " (" + file.string() + ")");
}

std::string to_string(TargetSource source) { return name_of(source, kTargetSourceNames); }

BoxSource parse_box_source(const std::string& name) { return parse_name(name, "box source", kBoxSourceNames); }

std::string to_string(BoxSource source) { return name_of(source, kBoxSourceNames); }

ActionScores parse_action_scores(const std::string& name) {
  return parse_name(name, "action scores", kActionScoresNames);
}

std::string to_string(ActionScores scores) { return name_of(scores, kActionScoresNames); }

int action_score_count(ActionScores scores) {
  switch (scores) {
    case ActionScores::kNone: return 0;
    case ActionScores::kSingle: return 2 * kNumDiscreteActions;
    case ActionScores::kJoint: return kNumDiscreteActions * kNumDiscreteActions;
  }
  return 0;
}

struct BatchEnv::Episode {
  std::mt19937_64 rng;
  std::optional<EpisodeStart> start;  // empty: the slot idles
  const BopImage* image = nullptr;
  int mesh = 0;      // mesh table entry of its object
  Pose pose;
  MaskStats stats;   // of the current pose in the reward frame (centroid, box in full-image px)
  BoundingBox box;   // the state's box channel
  std::array<double, 4> box_jitter{};  // its edges' offsets (left, top, right, bottom), fractions
  int steps = 0;
  bool ended = false;  // terminated or truncated by the last step: reset by the next
  uint64_t count = 0;  // episodes started in this slot
};

BatchEnv::BatchEnv(vulkan::Context& ctx, const BopDataset& dataset, const Mesh& mesh,
                   EpisodeSource source, const EnvConfig& config)
    : BatchEnv(ctx, dataset, ObjectMeshes{{0, mesh}}, std::move(source), config) {
  mesh_of_object_.clear();  // every object draws entry 0
}

BatchEnv::BatchEnv(vulkan::Context& ctx, const BopDataset& dataset, const ObjectMeshes& meshes,
                   EpisodeSource source, const EnvConfig& config)
    : ctx_(ctx), dataset_(dataset), config_(config), source_(std::move(source)) {
  if (config.num_envs <= 0 || config.max_steps <= 0)
    throw std::invalid_argument(fmt::format("environment: num_envs ({}) and max_steps ({}) must be "
                                            "positive", config.num_envs, config.max_steps));
  if (config.action_scores_every <= 0)
    throw std::invalid_argument(fmt::format("environment: action_scores_every ({}) must be positive (1: "
                                            "score every state)", config.action_scores_every));
  if (config.first_slot < 0)
    throw std::invalid_argument(fmt::format("environment: first_slot ({}) must not be negative", config.first_slot));
  if (!(config.box_jitter >= 0 && config.box_jitter < 1))
    throw std::invalid_argument(fmt::format("environment: box_jitter ({}) must be in [0, 1)", config.box_jitter));
  if (dataset.images().empty()) throw std::invalid_argument("environment: the dataset has no images");
  image_width_ = dataset.images().front().width;
  image_height_ = dataset.images().front().height;
  if (meshes.empty()) throw std::invalid_argument("environment: no meshes to draw");
  const MeshTable table = mesh_table(meshes);
  mesh_of_object_ = table.entry;
  std::vector<Bounds> bounds;
  for (const Mesh& mesh : table.meshes) bounds.push_back(mesh_bounds(mesh));
  meshes_ = std::make_unique<GpuMeshTable>(ctx, std::span<const Mesh>(table.meshes));
  scorer_ = std::make_unique<MaskScorer>(ctx, *meshes_, std::move(bounds), config.frame, config.num_envs);
  observation_ = std::make_unique<ObservationRenderer>(ctx, config.observation, config.num_envs,
                                                       image_width_, image_height_,
                                                       &scorer_->target_masks());
  episodes_.resize(config.num_envs);
  scores_requested_.assign(config.num_envs, 0);
  for (int i = 0; i < config.num_envs; ++i) episodes_[i].rng.seed(mix_seed(config.seed, uint64_t(config.first_slot + i)));
  rewards_.assign(config.num_envs, 0.f);
  terminated_.assign(config.num_envs, 0);
  truncated_.assign(config.num_envs, 0);
  infos_.assign(config.num_envs, {});
  set_action_scores(config.action_scores);
}

void BatchEnv::set_action_scores(ActionScores scores) {
  config_.action_scores = scores;
  action_scores_.assign(size_t(config_.num_envs) * action_score_count(scores), 0.f);
  action_scores_valid_.assign(scores == ActionScores::kNone ? 0 : config_.num_envs, 0);
}

void BatchEnv::request_action_scores(std::span<const uint8_t> slots) {
  if (slots.size() != size_t(config_.num_envs))
    throw std::invalid_argument(fmt::format("environment: {} score requests for {} episodes", slots.size(),
                                            config_.num_envs));
  for (size_t i = 0; i < slots.size(); ++i) scores_requested_[i] |= slots[i];
}

BatchEnv::~BatchEnv() = default;

std::span<const uint8_t> BatchEnv::observations() const { return observation_->states(); }
std::span<const uint8_t> BatchEnv::target_crops() const { return observation_->target_crops(); }

const Pose& BatchEnv::pose(int i) const { return episodes_.at(i).pose; }

const EpisodeStart& BatchEnv::start(int i) const {
  const Episode& e = episodes_.at(i);
  if (!e.start) throw std::out_of_range(fmt::format("environment: episode slot {} is idle", i));
  return *e.start;
}

const TargetFrame& BatchEnv::target(int i) const { return scorer_->target(i); }

bool BatchEnv::all_idle() const {
  for (const Episode& e : episodes_)
    if (e.start) return false;
  return true;
}

void BatchEnv::reset(std::optional<uint64_t> seed) {
  const auto t0 = Clock::now();
  std::vector<int> all(config_.num_envs);
  for (int i = 0; i < config_.num_envs; ++i) {
    all[i] = i;
    if (seed) episodes_[i].rng.seed(mix_seed(*seed, uint64_t(config_.first_slot + i)));
  }
  begin_episodes(all);
  finish_step(all);
  timings_.total += seconds_since(t0);
}

void BatchEnv::begin_episodes(std::span<const int> slots) {
  std::vector<TargetRequest> targets;
  std::vector<std::shared_ptr<const Image8>> masks;  // alive until the targets are set
  for (int i : slots) {
    Episode& e = episodes_[i];
    e.start = source_.next(e.rng);
    e.steps = 0;
    e.ended = false;
    if (!e.start) continue;
    const BopAnnotation& a = *e.start->annotation;
    e.image = dataset_.find_image(a.scene_id, a.im_id);
    if (!e.image)
      throw std::invalid_argument(fmt::format("environment: scene {} image {} is not in the dataset",
                                              a.scene_id, a.im_id));
    e.pose = e.start->initial;
    ++e.count;
    if (mesh_of_object_.empty()) {
      e.mesh = 0;
    } else {
      const auto m = mesh_of_object_.find(a.obj_id);
      if (m == mesh_of_object_.end())
        throw std::invalid_argument(fmt::format("environment: scene {} image {}: object {} has no mesh in "
                                                "this environment", a.scene_id, a.im_id, a.obj_id));
      e.mesh = m->second;
    }
    if (config_.box == BoxSource::kVisible && !e.start->given && a.bbox_visib.width <= 0)
      throw std::invalid_argument(fmt::format(
          "environment: scene {} image {} object {} has no bbox_visib (scene_gt_info.json), which the box "
          "source \"visible\" shows; use \"target\" (--box, [env] box, run.eval_box)", a.scene_id, a.im_id,
          a.obj_id));
    if (config_.box_jitter > 0) {
      std::normal_distribution<double> offset(0.0, config_.box_jitter);
      for (double& o : e.box_jitter) o = offset(e.rng);
    }
    if (const auto& given = e.start->given) {  // the scorer checks its sizes, naming it
      targets.push_back({.slot = i, .mesh = e.mesh, .K = e.image->K,
                         .mask = {given->mask, given->width, given->height},
                         .ignore = given->ignore.empty() ? MaskView{} : MaskView{given->ignore, given->width, given->height},
                         .name = given->name});
    } else if (config_.target == TargetSource::kRender) {
      if (!a.has_ground_truth)
        throw std::invalid_argument(fmt::format(
            "environment: scene {} image {} object {} has no ground truth to render a target from; use "
            "target masks from files (mask_visib or mask)", a.scene_id, a.im_id, a.obj_id));
      targets.push_back({.slot = i, .mesh = e.mesh, .K = e.image->K, .pose = a.pose, .name = target_name(a)});
    } else {
      const auto& path = target_mask_file(a, config_.target);
      masks.push_back(images_.get(path, 1));
      targets.push_back({.slot = i, .mesh = e.mesh, .K = e.image->K,
                         .mask = {masks.back()->pixels, masks.back()->width, masks.back()->height},
                         .name = target_name(a, path)});
    }
    const auto rgb = images_.get(e.image->rgb, 3);
    if (rgb->width != image_width_ || rgb->height != image_height_)
      throw std::invalid_argument(fmt::format("environment: {} is {}x{} but the dataset's images are "
                                              "{}x{}", e.image->rgb.string(), rgb->width, rgb->height,
                                              image_width_, image_height_));
    observation_->upload_image(i, rgb->pixels, e.image->K);
  }
  scorer_->set_targets(targets);
}

template <typename Action, typename Update>
void BatchEnv::step_impl(std::span<const Action> actions, Update&& update) {
  if (int(actions.size()) != config_.num_envs)
    throw std::invalid_argument(fmt::format("environment: {} actions for {} episodes",
                                            actions.size(), config_.num_envs));
  const auto t0 = Clock::now();
  // Every new pose first, then the commit: an action that is refused leaves every episode as it
  // was, so the caller can correct it and step again.
  std::vector<int> started, stepped;
  std::vector<Pose> poses;
  for (int i = 0; i < config_.num_envs; ++i) {
    Episode& e = episodes_[i];
    if (!e.start) continue;
    if (e.ended) {
      started.push_back(i);
      continue;
    }
    try {
      poses.push_back(update(actions[i], e));  // the new pose (from e.pose)
    } catch (const std::invalid_argument& error) {
      throw std::invalid_argument(fmt::format("environment: episode {}: {}", i, error.what()));
    }
    stepped.push_back(i);
  }
  for (size_t k = 0; k < stepped.size(); ++k) {
    episodes_[stepped[k]].pose = poses[k];
    ++episodes_[stepped[k]].steps;
  }
  begin_episodes(started);
  finish_step(started);
  ++timings_.steps;
  timings_.total += seconds_since(t0);
}

void BatchEnv::step(std::span<const DiscreteAction> actions) {
  step_impl(actions, [&](const DiscreteAction& a, Episode& e) {
    return apply_delta(e.pose, discrete_delta(a.rotation, a.translation, config_.discrete,
                                              e.image->K.fx, e.image->K.fy));
  });
}

void BatchEnv::step(std::span<const ContinuousAction> actions) {
  step_impl(actions, [](const ContinuousAction& a, Episode& e) {
    return apply_delta(e.pose, continuous_delta(a.quaternion, a.translation, e.image->K.fx, e.image->K.fy));
  });
}

void BatchEnv::finish_step(std::span<const int> started) {
  std::vector<ScoreRequest> requests;
  std::vector<int> slots;
  for (int i = 0; i < config_.num_envs; ++i) {
    rewards_[i] = 0.f;
    terminated_[i] = truncated_[i] = 0;
    infos_[i] = StepInfo{.active = episodes_[i].start.has_value(),
                         .episode = episodes_[i].count == 0 ? 0 : episodes_[i].count - 1};
    if (episodes_[i].start) {
      requests.push_back({i, episodes_[i].pose});
      slots.push_back(i);
    }
  }
  // The scored actions' poses follow, for every episode that can take another step (one that
  // this call truncates cannot; one that reaches the goal is only known after scoring).
  const auto candidates = config_.action_scores == ActionScores::kNone
                              ? std::vector<std::pair<int, int>>{}
                              : discrete_candidates(config_.action_scores == ActionScores::kJoint);
  std::vector<int> scored;
  for (int i : slots) {
    const Episode& e = episodes_[i];
    if (candidates.empty() || e.steps >= config_.max_steps) continue;
    const bool due = (int64_t(e.steps) + config_.first_slot + i) % config_.action_scores_every == 0;
    if (!due && !scores_requested_[i]) continue;
    for (auto [r, t] : candidates)
      requests.push_back({i, apply_delta(e.pose, discrete_delta(r, t, config_.discrete, e.image->K.fx,
                                                                e.image->K.fy))});
    scored.push_back(i);
  }
  std::fill(scores_requested_.begin(), scores_requested_.end(), 0);
  const double render0 = scorer_->render_seconds(), reduce0 = scorer_->reduce_seconds();
  const auto scores = scorer_->score(requests);
  timings_.render += scorer_->render_seconds() - render0;
  timings_.reductions += scorer_->reduce_seconds() - reduce0;

  std::vector<uint8_t> is_started(config_.num_envs, 0);
  for (int i : started) is_started[i] = 1;
  for (size_t k = 0; k < slots.size(); ++k) {
    const int i = slots[k];
    Episode& e = episodes_[i];
    const TargetFrame& frame = scorer_->target(i);
    const FrameScore& s = scores[k];
    StepInfo& info = infos_[i];
    info.iou = s.stats.iou();
    info.clipped = s.clipped;
    info.steps = e.steps;
    if (s.stats.centroid) info.centre_distance_px = glm::distance(*s.stats.centroid, frame.centroid);
    if (is_started[i]) {
      info.reset = true;
      info.iou_before = info.iou;
      const BoundingBox& visible = e.start->given ? frame.box : e.start->annotation->bbox_visib;
      e.box = config_.box == BoxSource::kInitial && s.stats.bbox ? *s.stats.bbox
              : config_.box == BoxSource::kVisible                ? visible
                                                                  : frame.box;
      if (config_.box_jitter > 0) e.box = jittered(e.box, e.box_jitter);
    } else {
      info.iou_before = e.stats.iou();
      info.reward = compute_reward(e.stats, s.stats, frame.centroid, config_.reward);
      rewards_[i] = float(info.reward.total);
      terminated_[i] = info.reward.goal;
      truncated_[i] = !info.reward.goal && e.steps >= config_.max_steps;
      e.ended = terminated_[i] || truncated_[i];
    }
    e.stats = s.stats;
  }
  fill_action_scores(scored, candidates, std::span(scores).subspan(slots.size()));
  render_states(slots);
}

void BatchEnv::fill_action_scores(std::span<const int> scored,
                                  std::span<const std::pair<int, int>> candidates,
                                  std::span<const FrameScore> scores) {
  std::fill(action_scores_.begin(), action_scores_.end(), 0.f);
  std::fill(action_scores_valid_.begin(), action_scores_valid_.end(), 0);
  const int count = action_score_count(config_.action_scores);
  const bool joint = config_.action_scores == ActionScores::kJoint;
  // Where the reward of {r, t} goes in an episode's row (envs/batch_env.h).
  const auto index = [&](int r, int t) { return joint ? kNumDiscreteActions * r + t : r ? r : kNumDiscreteActions + t; };
  for (size_t k = 0; k < scored.size(); ++k) {
    const int i = scored[k];
    const Episode& e = episodes_[i];
    if (e.ended) continue;  // the next step resets it
    const auto& centroid = scorer_->target(i).centroid;
    const auto pay = [&](const MaskStats& after) {
      return float(compute_reward(e.stats, after, centroid, config_.reward).total);
    };
    float* row = action_scores_.data() + size_t(i) * count;
    // The no-op leaves the pose, and so its render, unchanged.
    row[0] = pay(e.stats);
    if (!joint) row[kNumDiscreteActions] = row[0];
    for (size_t c = 0; c < candidates.size(); ++c)
      row[index(candidates[c].first, candidates[c].second)] = pay(scores[k * candidates.size() + c].stats);
    action_scores_valid_[i] = 1;
  }
}

void BatchEnv::render_states(std::span<const int> slots) {
  std::vector<StateRequest> requests;
  requests.reserve(slots.size());
  for (int i : slots) {
    const Episode& e = episodes_[i];
    requests.push_back({.slot = i, .mesh = e.mesh, .pose = e.pose,
                        .window = zoom_window(e.pose, e.image->K, e.box, e.stats.bbox, config_.zoom),
                        .box = e.box, .frame = scorer_->target(i).window});
  }
  const double render0 = observation_->render_device_seconds();
  const double composition0 = observation_->composition_device_seconds();
  observation_->render(*meshes_, requests);
  timings_.observation += observation_->last_render_seconds();
  timings_.state_render += observation_->render_device_seconds() - render0;
  timings_.state_composition += observation_->composition_device_seconds() - composition0;
}

}  // namespace posefree
