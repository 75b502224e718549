#include "train/config.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include <fmt/format.h>
#include <toml++/toml.h>

namespace posefree {
namespace {

// One list of every field, used to read, write and check them: f(table, key, field).
template <typename Config, typename F>
void for_each_field(Config& c, F&& f) {
  f("env", "num_envs", c.env.num_envs);
  f("env", "max_steps", c.env.max_steps);
  f("env", "state_width", c.env.observation.width);
  f("env", "state_height", c.env.observation.height);
  f("env", "frame_width", c.env.frame.width);
  f("env", "frame_height", c.env.frame.height);
  f("env", "frame_scale", c.env.frame.scale);
  f("env", "zoom_scale", c.env.zoom.scale);
  f("env", "target", c.env.target);
  f("env", "target_channel", c.env.observation.target_channel);
  f("env", "box_coverage", c.env.observation.box_coverage);
  f("env", "box", c.env.box);
  f("env", "box_jitter", c.env.box_jitter);
  f("actions", "rotation_small_deg", c.env.discrete.rotation_small_deg);
  f("actions", "rotation_large_deg", c.env.discrete.rotation_large_deg);
  f("actions", "translation_small_px", c.env.discrete.translation_small_px);
  f("actions", "translation_large_px", c.env.discrete.translation_large_px);
  f("actions", "depth_small_log", c.env.discrete.depth_small_log);
  f("actions", "depth_large_log", c.env.discrete.depth_large_log);
  f("reward", "x_thr", c.env.reward.x_thr);
  f("reward", "iou_thr", c.env.reward.iou_thr);
  f("reward", "alpha", c.env.reward.alpha);
  f("reward", "beta", c.env.reward.beta);
  f("reward", "sigma_c", c.env.reward.sigma_c);
  f("reward", "sigma_g", c.env.reward.sigma_g);
  f("reward", "continuous_f", c.env.reward.continuous_f);
  f("reward", "centre_difference", c.env.reward.centre_difference);
  f("noise", "rotation_sd_deg", c.noise.rotation_sd_deg);
  f("noise", "rotation_max_deg", c.noise.rotation_max_deg);
  f("noise", "translation_sd_x_mm", c.noise.translation_sd_mm.x);
  f("noise", "translation_sd_y_mm", c.noise.translation_sd_mm.y);
  f("noise", "translation_sd_z_mm", c.noise.translation_sd_mm.z);
  f("noise", "train_min_scale", c.train_noise_min_scale);
  f("network", "backbone", c.network.backbone);
  f("network", "hidden", c.network.hidden);
  f("network", "discrete", c.network.discrete);
  f("network", "mask_head", c.network.mask_head);
  f("network", "segmenter", c.network.segmenter);
  f("ppo", "lr", c.ppo.lr);
  f("ppo", "weights_ema", c.ppo.weights_ema);
  f("ppo", "gamma", c.ppo.gamma);
  f("ppo", "gae_lambda", c.ppo.gae_lambda);
  f("ppo", "clip", c.ppo.clip);
  f("ppo", "value_coef", c.ppo.value_coef);
  f("ppo", "entropy_coef", c.ppo.entropy_coef);
  f("ppo", "batch", c.ppo.batch);
  f("ppo", "epochs", c.ppo.epochs);
  f("ppo", "target_kl", c.ppo.target_kl);
  f("ppo", "rollout_steps", c.ppo.rollout_steps);
  f("ppo", "max_grad_norm", c.ppo.max_grad_norm);
  f("ppo", "normalize_advantages", c.ppo.normalize_advantages);
  f("ppo", "head_baselines", c.ppo.head_baselines);
  f("vtrace", "n_steps", c.vtrace.n_steps);
  f("vtrace", "rho_bar", c.vtrace.rho_bar);
  f("vtrace", "c_bar", c.vtrace.c_bar);
  f("vtrace", "on_off_ratio", c.vtrace.on_off_ratio);
  f("vtrace", "replay_rollouts", c.vtrace.replay_rollouts);
  f("vtrace", "batch", c.vtrace.batch);
  f("vtrace", "priority_alpha", c.vtrace.priority_alpha);
  f("imitation", "iterations", c.imitation.iterations);
  f("imitation", "teacher", c.imitation.teacher);
  f("imitation", "temperature", c.imitation.temperature);
  f("imitation", "condition_on_student", c.imitation.condition_on_student);
  f("imitation", "noop_margin", c.imitation.noop_margin);
  f("imitation", "teacher_start", c.imitation.teacher_start);
  f("imitation", "teacher_end", c.imitation.teacher_end);
  f("imitation", "teacher_iterations", c.imitation.teacher_iterations);
  f("imitation", "label_every", c.imitation.label_every);
  f("imitation", "epochs", c.imitation.epochs);
  f("imitation", "batch", c.imitation.batch);
  f("imitation", "ppo_coef", c.imitation.ppo_coef);
  f("imitation", "mask_coef", c.imitation.mask_coef);
  f("run", "iterations", c.run.iterations);
  f("run", "checkpoint_every", c.run.checkpoint_every);
  f("run", "minutes", c.run.minutes);
  f("run", "threads", c.run.threads);
  f("run", "test_fraction", c.run.test_fraction);
  f("run", "holdout", c.run.holdout);
  f("run", "holdout_gap", c.run.holdout_gap);
  f("run", "split_seed", c.run.split_seed);
  f("run", "validation_fraction", c.run.validation_fraction);
  f("run", "patience", c.run.patience);
  f("run", "eval_every", c.run.eval_every);
  f("run", "eval_episodes", c.run.eval_episodes);
  f("run", "eval_repeats", c.run.eval_repeats);
  f("run", "eval_steps", c.run.eval_steps);
  f("run", "eval_box", c.run.eval_box);
  f("run", "objects", c.run.objects);
  f("run", "extra_datasets", c.run.extra_datasets);
  f("run", "extra_share", c.run.extra_share);
  f("run", "split", c.run.split);
  f("run", "min_visib", c.run.min_visib);
  f("run", "seed", c.run.seed);
}

void require_key(bool ok, const char* key, const std::string& what) {
  if (!ok) throw std::invalid_argument(fmt::format("training config: {} {}", key, what));
}

}  // namespace

void validate(const TrainConfig& c) {
  require_key(c.env.num_envs > 0, "env.num_envs", "must be positive");
  require_key(c.env.max_steps > 0, "env.max_steps", "must be positive");
  require_key(c.network.backbone == "light" || c.network.backbone == "medium" || c.network.backbone == "flownet",
          "network.backbone", "must be \"light\", \"medium\" or \"flownet\"");
  require_key(c.network.hidden > 0, "network.hidden", "must be positive");
  require_key(c.ppo.lr > 0, "ppo.lr", "must be positive");
  require_key(!c.env.observation.box_coverage || c.env.observation.target_channel == TargetChannel::kBox,
          "env.box_coverage", "draws the box channel: it needs target_channel = \"box\"");
  require_key(c.env.box_jitter >= 0 && c.env.box_jitter < 1, "env.box_jitter",
              "must be in [0, 1): each box edge's standard deviation as a fraction of the box's extent");
  require_key(c.ppo.weights_ema >= 0 && c.ppo.weights_ema < 1, "ppo.weights_ema", "must be in [0, 1) (0: no average)");
  require_key(c.ppo.gamma > 0 && c.ppo.gamma <= 1, "ppo.gamma", "must be in (0, 1]");
  require_key(c.ppo.gae_lambda >= 0 && c.ppo.gae_lambda <= 1, "ppo.gae_lambda", "must be in [0, 1]");
  require_key(c.ppo.clip > 0, "ppo.clip", "must be positive");
  require_key(c.ppo.target_kl >= 0, "ppo.target_kl", "must be >= 0 (0: no early stop)");
  require_key(!c.ppo.head_baselines || c.network.discrete, "ppo.head_baselines",
          "needs discrete actions (network.discrete = true)");
  require_key(c.ppo.batch > 0 && c.ppo.epochs > 0 && c.ppo.rollout_steps > 0, "ppo.batch/epochs/rollout_steps",
          "must be positive");
  require_key(c.vtrace.n_steps > 0 && c.vtrace.n_steps <= c.ppo.rollout_steps, "vtrace.n_steps",
          "must be in [1, ppo.rollout_steps]");
  require_key(c.vtrace.c_bar > 0 && c.vtrace.rho_bar >= c.vtrace.c_bar, "vtrace.rho_bar",
          "must be >= vtrace.c_bar > 0");
  require_key(c.vtrace.on_off_ratio >= 0, "vtrace.on_off_ratio", "must be >= 0 (0: no off-policy updates)");
  require_key(c.vtrace.replay_rollouts > 0 && c.vtrace.batch > 0, "vtrace.replay_rollouts/batch", "must be positive");
  require_key(c.run.iterations >= 0 && c.run.checkpoint_every > 0, "run.iterations/checkpoint_every",
          "must be >= 0 and > 0");
  require_key(c.run.threads > 0, "run.threads", "must be positive");
  require_key(c.run.minutes >= 0 && std::isfinite(c.run.minutes), "run.minutes", "must be >= 0 (0: no time limit)");
  require_key(c.train_noise_min_scale > 0 && c.train_noise_min_scale <= 1, "noise.train_min_scale", "must be in (0, 1]");
  require_key(c.run.test_fraction >= 0 && c.run.test_fraction < 1, "run.test_fraction", "must be in [0, 1)");
  require_key(c.run.holdout_gap >= 0 && c.run.test_fraction + c.run.holdout_gap < 1, "run.holdout_gap",
          "must be >= 0, with run.test_fraction + run.holdout_gap < 1 (some images must be left to train on)");
  require_key(c.run.validation_fraction == 0 ||
                  (c.run.validation_fraction > 0 &&
                   c.run.test_fraction + c.run.validation_fraction + 2 * c.run.holdout_gap < 1),
              "run.validation_fraction",
              "must be >= 0, with run.test_fraction + run.validation_fraction + 2 run.holdout_gap < 1 (a gap "
              "precedes each of the validation and held-out blocks; some images must be left to train on)");
  require_key(c.run.patience >= 0, "run.patience", "must be >= 0 (0: no early stopping)");
  require_key(c.run.patience == 0 || (c.run.validation_fraction > 0 && c.run.eval_every > 0), "run.patience",
              "stops on the validation block's figures: it needs run.validation_fraction > 0 and run.eval_every > 0");
  for (int id : c.run.objects) require_key(id > 0, "run.objects", "must hold positive object ids");
  require_key(c.run.extra_share >= 0 && c.run.extra_share <= 1, "run.extra_share", "must be in [0, 1]");
  require_key(c.run.eval_repeats > 0 && c.run.eval_episodes >= 0 && c.run.eval_steps >= 0,
          "run.eval_repeats/eval_episodes/eval_steps", "must be positive / not negative");
  const ImitationConfig& im = c.imitation;
  require_key(im.iterations >= 0, "imitation.iterations", "must be >= 0 (0: PPO from the start)");
  require_key(im.iterations == 0 || c.network.discrete, "imitation.iterations",
          "needs discrete actions (network.discrete = true): the teacher scores the discrete ops");
  require_key(im.teacher != ActionScores::kNone, "imitation.teacher", "must be \"single\" or \"joint\"");
  require_key(im.temperature >= 0, "imitation.temperature", "must be >= 0 (0: the teacher's argmax)");
  require_key(im.noop_margin >= 0, "imitation.noop_margin", "must be >= 0 (0: none)");
  require_key(!im.condition_on_student || im.teacher == ActionScores::kJoint, "imitation.condition_on_student",
          "needs imitation.teacher = \"joint\" (single-op scores hold no pairs of two ops)");
  require_key(im.teacher_start >= 0 && im.teacher_start <= 1 && im.teacher_end >= 0 && im.teacher_end <= 1,
          "imitation.teacher_start/teacher_end", "must be in [0, 1]");
  require_key(im.teacher_iterations >= 0, "imitation.teacher_iterations", "must be >= 0");
  require_key(im.label_every > 0, "imitation.label_every", "must be positive (1: the teacher labels every state)");
  require_key(im.label_every == 1 || !c.ppo.head_baselines, "imitation.label_every",
              "must be 1 with ppo.head_baselines, whose baselines need every state's scores");
  require_key(im.epochs > 0 && im.batch > 0, "imitation.epochs/batch", "must be positive");
  require_key(im.ppo_coef >= 0, "imitation.ppo_coef", "must be >= 0");
  require_key(im.mask_coef >= 0, "imitation.mask_coef", "must be >= 0");
  require_key(!c.network.mask_head || im.iterations > 0, "network.mask_head",
          "is trained by the imitation update: set imitation.iterations > 0");
  require_key(!c.network.segmenter || im.iterations > 0, "network.segmenter",
          "is trained by the imitation update: set imitation.iterations > 0");
  require_key(!(c.network.segmenter && c.network.mask_head), "network.segmenter",
          "and network.mask_head are two ways to learn the mask: set one of them");
}

double teacher_share(const ImitationConfig& c, int iteration) {
  if (c.teacher_iterations <= 0 || iteration >= c.teacher_iterations) return c.teacher_end;
  const double u = double(std::max(iteration - 1, 0)) / double(std::max(c.teacher_iterations - 1, 1));
  return c.teacher_start + (c.teacher_end - c.teacher_start) * u;
}

TrainConfig load_train_config(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("training config: cannot read " + path.string());
  std::stringstream text;
  text << in.rdbuf();
  return parse_train_config(text.str(), path.string());
}

namespace {

// The TOML text parsed; a syntax error names the source and line.
toml::table parse_toml(const std::string& text, const std::string& source) {
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw std::invalid_argument(fmt::format("{}:{}: {}", source, e.source().begin.line,
                                            std::string(e.description())));
  }
}

// The configuration a parsed file gives over the defaults, checked.
TrainConfig config_from(const toml::table& file, const std::string& source) {
  struct Path { std::string s; std::string string() const { return s; } } path{source};
  TrainConfig c;
  std::set<std::string> known;
  for_each_field(c, [&](const char* table, const char* key, auto& field) {
    known.insert(std::string(table) + "." + key);
    const toml::node* node = file[table][key].node();
    if (!node) return;
    using T = std::decay_t<decltype(field)>;
    auto bad = [&](const char* expected) {
      return std::invalid_argument(fmt::format("{}: {}.{} must be {}", path.string(), table, key, expected));
    };
    if constexpr (std::is_same_v<T, bool>) {
      if (!node->is_boolean()) throw bad("true or false");
      field = node->as_boolean()->get();
    } else if constexpr (std::is_integral_v<T>) {
      if (!node->is_integer()) throw bad("an integer");
      field = T(node->as_integer()->get());
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!node->is_number()) throw bad("a number");
      field = T(node->value<double>().value());
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!node->is_string()) throw bad("a string");
      field = node->as_string()->get();
    } else if constexpr (std::is_same_v<T, std::vector<int>>) {
      const toml::array* list = node->as_array();
      if (!list) throw bad("an array of integers");
      field.clear();
      for (const toml::node& item : *list) {
        if (!item.is_integer()) throw bad("an array of integers");
        field.push_back(int(item.as_integer()->get()));
      }
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      const toml::array* list = node->as_array();
      if (!list) throw bad("an array of strings");
      field.clear();
      for (const toml::node& item : *list) {
        if (!item.is_string()) throw bad("an array of strings");
        field.push_back(item.as_string()->get());
      }
    } else {  // an enum: its parser names the accepted values
      if (!node->is_string()) throw bad("a string");
      try {
        const std::string& name = node->as_string()->get();
        if constexpr (std::is_same_v<T, BoxSource>) field = parse_box_source(name);
        else if constexpr (std::is_same_v<T, TargetChannel>) field = parse_target_channel(name);
        else if constexpr (std::is_same_v<T, ActionScores>) field = parse_action_scores(name);
        else if constexpr (std::is_same_v<T, Holdout>) field = parse_holdout(name);
        else field = parse_target_source(name);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(fmt::format("{}: {}.{}: {}", path.string(), table, key, e.what()));
      }
    }
  });
  for (const auto& [table, contents] : file) {
    if (!contents.is_table())
      throw std::invalid_argument(fmt::format("{}: top-level key '{}' is not a table", path.string(), table.str()));
    for (const auto& [key, _] : *contents.as_table())
      if (!known.count(std::string(table.str()) + "." + std::string(key.str())))
        throw std::invalid_argument(fmt::format("{}: unknown key {}.{}", path.string(), table.str(), key.str()));
  }
  try {
    validate(c);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path.string() + ": " + e.what());
  }
  return c;
}

}  // namespace

TrainConfig parse_train_config(const std::string& text, const std::string& source) {
  return config_from(parse_toml(text, source), source);
}

TrainConfig parse_stored_train_config(const std::string& text, const std::string& source) {
  const toml::table file = parse_toml(text, source);
  TrainConfig c = config_from(file, source);
  // Runs from before run.holdout existed held out images by hash.
  if (!file["run"]["holdout"]) c.run.holdout = Holdout::kHashed;
  return c;
}

std::string to_toml(const TrainConfig& config) {
  TrainConfig c = config;
  std::map<std::string, toml::table> tables;
  std::vector<std::string> order;
  for_each_field(c, [&](const char* table, const char* key, auto& field) {
    if (!tables.count(table)) order.push_back(table);
    using T = std::decay_t<decltype(field)>;
    if constexpr (std::is_enum_v<T>)
      tables[table].insert(key, to_string(field));
    else if constexpr (std::is_same_v<T, std::vector<int>>) {
      toml::array list;
      for (int v : field) list.push_back(int64_t(v));
      tables[table].insert(key, list);
    } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
      toml::array list;
      for (const std::string& v : field) list.push_back(v);
      tables[table].insert(key, list);
    }
    else if constexpr (std::is_same_v<T, uint64_t>) tables[table].insert(key, int64_t(field));
    else if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) tables[table].insert(key, int64_t(field));
    else tables[table].insert(key, field);
  });
  std::ostringstream out;
  for (const std::string& t : order) out << '[' << t << "]\n" << tables[t] << "\n\n";
  return out.str();
}

}  // namespace posefree
