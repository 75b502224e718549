#include "envs/batch_env.h"

#include <chrono>
#include <map>
#include <stdexcept>

#include <fmt/format.h>

namespace posefree {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}


}  // namespace

TargetSource parse_target_source(const std::string& name) {
  if (name == "render") return TargetSource::kRender;
  if (name == "mask_visib") return TargetSource::kMaskVisib;
  if (name == "mask") return TargetSource::kMask;
  throw std::invalid_argument("unknown target source '" + name + "' (use render, mask_visib or mask)");
}

std::string to_string(TargetSource source) {
  switch (source) {
    case TargetSource::kRender: return "render";
    case TargetSource::kMaskVisib: return "mask_visib";
    case TargetSource::kMask: return "mask";
  }
  return "?";
}

BoxSource parse_box_source(const std::string& name) {
  if (name == "target") return BoxSource::kTarget;
  if (name == "initial") return BoxSource::kInitial;
  throw std::invalid_argument("unknown box source '" + name + "' (use target or initial)");
}

std::string to_string(BoxSource source) { return source == BoxSource::kTarget ? "target" : "initial"; }

struct BatchEnv::Episode {
  std::mt19937_64 rng;
  std::optional<EpisodeStart> start;  // empty: the slot idles
  const BopImage* image = nullptr;
  Pose pose;
  MaskStats stats;   // of the current pose in the reward frame (centroid, box in full-image px)
  BoundingBox box;   // the state's box channel
  std::vector<Pose> single_op;  // this step's pose with only the rotation op, only the translation op
  int steps = 0;
  bool ended = false;  // terminated or truncated by the last step: reset by the next
  uint64_t count = 0;  // episodes started in this slot
};

BatchEnv::BatchEnv(vulkan::Context& ctx, const BopDataset& dataset, const Mesh& mesh,
                   EpisodeSource source, const EnvConfig& config)
    : ctx_(ctx), dataset_(dataset), config_(config), source_(std::move(source)) {
  if (config.num_envs <= 0 || config.max_steps <= 0)
    throw std::invalid_argument(fmt::format("environment: num_envs ({}) and max_steps ({}) must be "
                                            "positive", config.num_envs, config.max_steps));
  if (dataset.images().empty()) throw std::invalid_argument("environment: the dataset has no images");
  image_width_ = dataset.images().front().width;
  image_height_ = dataset.images().front().height;
  bounds_ = mesh_bounds(mesh);
  mesh_ = std::make_unique<GpuMesh>(ctx, mesh);
  scorer_ = std::make_unique<MaskScorer>(ctx, *mesh_, bounds_, config.frame, config.num_envs);
  observation_ = std::make_unique<ObservationRenderer>(ctx, config.observation, config.num_envs,
                                                       image_width_, image_height_,
                                                       &scorer_->target_masks());
  episodes_.resize(config.num_envs);
  for (int i = 0; i < config.num_envs; ++i) episodes_[i].rng.seed(mix_seed(config.seed, i));
  rewards_.assign(config.num_envs, 0.f);
  terminated_.assign(config.num_envs, 0);
  truncated_.assign(config.num_envs, 0);
  infos_.assign(config.num_envs, {});
  if (config.single_op_rewards) single_op_rewards_.assign(config.num_envs, {});
}

BatchEnv::~BatchEnv() = default;

std::span<const uint8_t> BatchEnv::observations() const { return observation_->states(); }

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
    if (seed) episodes_[i].rng.seed(mix_seed(*seed, i));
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
    e.single_op.clear();
    if (!e.start) continue;
    const BopAnnotation& a = *e.start->annotation;
    e.image = dataset_.find_image(a.scene_id, a.im_id);
    if (!e.image)
      throw std::invalid_argument(fmt::format("environment: scene {} image {} is not in the dataset",
                                              a.scene_id, a.im_id));
    e.pose = e.start->initial;
    ++e.count;
    if (config_.target == TargetSource::kRender) {
      targets.push_back({.slot = i, .K = e.image->K, .pose = a.pose});
    } else {
      const auto& path = config_.target == TargetSource::kMaskVisib ? a.mask_visib : a.mask;
      if (path.empty())
        throw std::invalid_argument(fmt::format(
            "environment: scene {} image {} object {} has no {} file; use the render target source "
            "(masks from the ground-truth poses)", a.scene_id, a.im_id, a.obj_id, to_string(config_.target)));
      masks.push_back(images_.get(path, 1));
      targets.push_back({.slot = i, .K = e.image->K,
                         .mask = {masks.back()->pixels, masks.back()->width, masks.back()->height}});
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
  std::vector<int> started;
  for (int i = 0; i < config_.num_envs; ++i) {
    Episode& e = episodes_[i];
    if (!e.start) continue;
    if (e.ended) {
      started.push_back(i);
      continue;
    }
    try {
      e.pose = update(actions[i], e);  // the new pose (from e.pose)
    } catch (const std::invalid_argument& error) {
      throw std::invalid_argument(fmt::format("environment: episode {}: {}", i, error.what()));
    }
    ++e.steps;
  }
  begin_episodes(started);
  finish_step(started);
  ++timings_.steps;
  timings_.total += seconds_since(t0);
}

void BatchEnv::step(std::span<const DiscreteAction> actions) {
  step_impl(actions, [&](const DiscreteAction& a, Episode& e) {
    const Intrinsics& K = e.image->K;
    const auto delta = [&](int rotation, int translation) {
      return discrete_delta(rotation, translation, config_.discrete, K.fx, K.fy);
    };
    if (config_.single_op_rewards)
      e.single_op = {apply_delta(e.pose, delta(a.rotation, 0)), apply_delta(e.pose, delta(0, a.translation))};
    return apply_delta(e.pose, delta(a.rotation, a.translation));
  });
}

void BatchEnv::step(std::span<const ContinuousAction> actions) {
  if (config_.single_op_rewards)
    throw std::invalid_argument("environment: single_op_rewards needs discrete actions");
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
  // The single-op poses follow, two per episode that stepped (set by step(), cleared when an
  // episode begins), in slot order.
  for (SingleOpRewards& r : single_op_rewards_) r = {};
  std::vector<int> single_op_slots;
  for (int i : slots) {
    if (episodes_[i].single_op.empty()) continue;
    for (const Pose& p : episodes_[i].single_op) requests.push_back({i, p});
    single_op_slots.push_back(i);
  }
  const double render0 = scorer_->render_seconds(), reduce0 = scorer_->reduce_seconds();
  const auto scores = scorer_->score(requests);
  timings_.render += scorer_->render_seconds() - render0;
  timings_.reductions += scorer_->reduce_seconds() - reduce0;

  for (size_t k = 0; k < single_op_slots.size(); ++k) {  // against the stats before the step
    const int i = single_op_slots[k];
    const auto pay = [&](const FrameScore& s) {
      return float(compute_reward(episodes_[i].stats, s.stats, scorer_->target(i).centroid, config_.reward).total);
    };
    single_op_rewards_[i] = {.rotation_only = pay(scores[slots.size() + 2 * k]),
                             .translation_only = pay(scores[slots.size() + 2 * k + 1])};
    episodes_[i].single_op.clear();
  }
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
      e.box = config_.box == BoxSource::kInitial && s.stats.bbox ? *s.stats.bbox : frame.box;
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
  render_states(slots);
}

void BatchEnv::render_states(std::span<const int> slots) {
  std::vector<StateRequest> requests;
  requests.reserve(slots.size());
  for (int i : slots) {
    const Episode& e = episodes_[i];
    requests.push_back({.slot = i, .pose = e.pose,
                        .window = zoom_window(e.pose, e.image->K, e.box, e.stats.bbox, config_.zoom),
                        .box = e.box, .frame = scorer_->target(i).window});
  }
  observation_->render(*mesh_, requests);
  timings_.observation += observation_->last_render_seconds();
}

}  // namespace posefree
