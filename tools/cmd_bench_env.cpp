// posefree bench env: environment steps per second of the batched environment, with the time of
// a step split into the reward frame's render and reductions (device timestamps), the state
// (one pass: render at the zoom and composition; wall time) and everything else; optionally with
// the teacher's action scores on (--action-scores) and with episodes of several objects in every
// batch (--objects: then each object also runs alone, and a mixed batch is compared with the same
// episode steps as one-object batches); --state sets the state's size (EnvConfig's 128x96 by
// default; the shipped policies use 64x48). --soak N instead steps one environment for N environment steps and
// reports the process's memory along the way (a leak shows as growth).
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "envs/batch_env.h"
#include "envs/synth.h"
#include "tools/commands.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

struct BenchEnvOptions {
  std::filesystem::path dataset;  // empty: a synthetic dataset of the shipped mesh
  std::string split = "test";
  std::vector<int> objects;       // empty: the dataset's first object; several: mixed batches
  std::vector<int> envs{64, 256};
  std::vector<std::string> action_scores{"none"};
  std::vector<std::string> scoring{"fused"};
  int steps = 20;
  int warmup = 3;
  std::string lod = "auto";
  std::filesystem::path out = "out/bench_env";
  std::string device;
  int64_t soak = 0;  // environment steps of the soak run; 0: the benchmark rows
  EnvConfig env;     // EnvConfig's defaults, as posefree.VectorEnv's (tools/bench_python.py compares them)
  std::vector<int> state{env.observation.width, env.observation.height};
};

// The process's resident set and its peak (kB), from /proc/self/status; -1 where unavailable.
struct Memory {
  int64_t rss_kb = -1, peak_kb = -1;
};
Memory process_memory() {
  Memory m;
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);) {
    const auto value = [&] { return std::stoll(line.substr(line.find(':') + 1)); };
    if (line.rfind("VmRSS:", 0) == 0) m.rss_kb = value();
    if (line.rfind("VmHWM:", 0) == 0) m.peak_kb = value();
  }
  return m;
}

struct Row {
  std::vector<int> objects;  // of the environment's episodes
  int envs = 0;
  std::string scores, scoring;
  double steps_per_s = 0, ms_per_step = 0, render = 0, reductions = 0, observation = 0, other = 0;
  double state_render = 0, state_composition = 0;  // parts of observation
  std::map<int, int64_t> episode_steps;            // of the timed steps, by object
};

// Steps `env` with uniformly random discrete actions (a fixed seed, so runs compare).
class RandomStepper {
 public:
  explicit RandomStepper(BatchEnv& env) : env_(env), actions_(size_t(env.num_envs())) {}
  void step() {
    for (auto& a : actions_) a = {pick_(rng_), pick_(rng_)};
    env_.step(actions_);
  }

 private:
  BatchEnv& env_;
  std::mt19937 rng_{1};
  std::uniform_int_distribution<int> pick_{0, kNumDiscreteActions - 1};
  std::vector<DiscreteAction> actions_;
};

// `objects`: the episodes draw the dataset's annotations of these objects only.
Row measure(vulkan::Context& ctx, const BopDataset& data, const ObjectMeshes& meshes, std::vector<int> objects,
            int envs, ActionScores scores, const std::string& scoring, const BenchEnvOptions& o) {
  EnvConfig config = o.env;
  config.num_envs = envs;
  config.action_scores = scores;
  config.frame.fused = scoring == "fused";
  std::vector<const BopAnnotation*> annotations = data.annotations();
  std::erase_if(annotations, [&](const BopAnnotation* a) { return !std::ranges::count(objects, a->obj_id); });
  BatchEnv env(ctx, data, meshes, EpisodeSource::noisy_ground_truth(std::move(annotations)), config);
  env.reset(config.seed);
  RandomStepper stepper(env);
  const auto step = [&] { stepper.step(); };
  for (int i = 0; i < o.warmup; ++i) step();
  const EnvTimings before = env.timings();
  Progress bar(fmt::format("objects {}, B = {}, action scores {}, {} scoring", fmt::join(objects, ","), envs,
                           to_string(scores), scoring),
               size_t(o.steps));
  Row r{.objects = std::move(objects), .envs = envs, .scores = to_string(scores), .scoring = scoring};
  for (int i = 0; i < o.steps; ++i) {
    for (int k = 0; k < envs; ++k)
      if (const BopAnnotation* a = env.start(k).annotation) ++r.episode_steps[a->obj_id];
    step();
    bar.advance();
  }
  bar.finish();
  const EnvTimings& t = env.timings();
  const double total = t.total - before.total;
  r.ms_per_step = 1000 * total / o.steps;
  r.steps_per_s = double(envs) * o.steps / total;
  r.render = (t.render - before.render) / total;
  r.reductions = (t.reductions - before.reductions) / total;
  r.observation = (t.observation - before.observation) / total;
  r.other = 1.0 - r.render - r.reductions - r.observation;
  r.state_render = (t.state_render - before.state_render) / total;
  r.state_composition = (t.state_composition - before.state_composition) / total;
  return r;
}

// Steps one environment of B = the first --envs for `o.soak` environment steps (o.soak / B batch
// steps, rounded up) with random actions, episodes resetting as they end, and records the memory
// at ten points after the warm-up. On lavapipe device memory is process memory, so the RSS
// covers both; the device allocations are fixed when the environment is made.
void soak(vulkan::Context& ctx, const BopDataset& data, const ObjectMeshes& meshes, const BenchEnvOptions& o) {
  EnvConfig config = o.env;
  config.num_envs = o.envs.front();
  config.action_scores = parse_action_scores(o.action_scores.front());
  BatchEnv env(ctx, data, meshes, EpisodeSource::noisy_ground_truth(data.annotations()), config);
  env.reset(config.seed);
  RandomStepper stepper(env);
  const auto step = [&] { stepper.step(); };
  for (int i = 0; i < o.warmup; ++i) step();
  const int64_t batch_steps = (o.soak + config.num_envs - 1) / config.num_envs;
  nlohmann::json points = nlohmann::json::array();
  const auto record = [&](int64_t done) {
    const Memory m = process_memory();
    points.push_back({{"env_steps", done * config.num_envs}, {"rss_kb", m.rss_kb}, {"peak_kb", m.peak_kb}});
  };
  record(0);
  Progress bar(fmt::format("soak: B = {}, {} environment steps", config.num_envs, batch_steps * config.num_envs),
               size_t(batch_steps));
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t i = 1; i <= batch_steps; ++i) {
    step();
    bar.advance();
    if (i * 10 / batch_steps != (i - 1) * 10 / batch_steps) record(i);
  }
  bar.finish();
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("\n{:>14} {:>12} {:>12}\n", "env steps", "RSS (MiB)", "peak (MiB)");
  for (const auto& p : points)
    fmt::print("{:>14} {:>12.1f} {:>12.1f}\n", p["env_steps"].get<int64_t>(), p["rss_kb"].get<int64_t>() / 1024.0,
               p["peak_kb"].get<int64_t>() / 1024.0);
  const double growth = (points.back()["rss_kb"].get<double>() - points.front()["rss_kb"].get<double>()) / 1024.0;
  // The second point on: the first interval still fills caches (images, allocator pools).
  const double late = (points.back()["rss_kb"].get<double>() - points[1]["rss_kb"].get<double>()) / 1024.0;
  fmt::print("RSS growth: {:+.1f} MiB over the run, {:+.1f} MiB after its first tenth; {:.0f} env steps/s; "
             "device allocations of the environment are fixed at creation\n",
             growth, late, double(batch_steps) * config.num_envs / seconds);
  const nlohmann::json json{{"device", ctx.info().name}, {"envs", config.num_envs},
                            {"action_scores", o.action_scores.front()}, {"env_steps", batch_steps * config.num_envs},
                            {"seconds", seconds}, {"rss_growth_mib", growth}, {"rss_growth_after_first_tenth_mib", late},
                            {"points", points}};
  write_file_atomically(o.out / "soak.json", json.dump(2) + "\n");
  spdlog::info("wrote {}", (o.out / "soak.json").string());
}

// Each mixed row against the same episode steps run as one-object batches: the time those take
// is, per object, its share of the mixed row's episode steps over its own rate, so the rate to
// compare with is the harmonic mean of the one-object rates weighted by those shares.
nlohmann::json print_mixed_summary(const std::vector<Row>& rows) {
  nlohmann::json out = nlohmann::json::array();
  fmt::print("\nMixed batches vs the same episode steps as one-object batches "
             "(shares: the mixed row's episode steps):\n");
  for (const Row& mixed : rows) {
    if (mixed.objects.size() < 2) continue;
    int64_t steps = 0;
    for (const auto& [id, n] : mixed.episode_steps) steps += n;
    double seconds = 0;  // the mixed row's episode steps at the one-object rates
    std::vector<std::string> parts;
    for (const auto& [id, n] : mixed.episode_steps) {
      const auto alone = std::find_if(rows.begin(), rows.end(), [&](const Row& r) {
        return r.objects == std::vector<int>{id} && r.envs == mixed.envs && r.scores == mixed.scores &&
               r.scoring == mixed.scoring;
      });
      if (alone == rows.end()) throw std::logic_error("bench env: object " + std::to_string(id) + " did not run alone");
      seconds += double(n) / alone->steps_per_s;
      parts.push_back(fmt::format("{} {:.0f} ({:.0f}%)", id, alone->steps_per_s, 100.0 * double(n) / double(steps)));
    }
    const double one_object = double(steps) / seconds;
    fmt::print("  B {:>5} {:>6} {:>7}: mixed {:>7.0f}/s, one-object {:>7.0f}/s (objects {}): {:.2f}x\n", mixed.envs,
               mixed.scores, mixed.scoring, mixed.steps_per_s, one_object, fmt::join(parts, ", "),
               mixed.steps_per_s / one_object);
    out.push_back({{"envs", mixed.envs}, {"action_scores", mixed.scores}, {"scoring", mixed.scoring},
                   {"mixed_env_steps_per_s", mixed.steps_per_s}, {"one_object_env_steps_per_s", one_object},
                   {"ratio", mixed.steps_per_s / one_object}});
  }
  return out;
}

void run_bench_env(BenchEnvOptions o) {
  o.env.observation.width = o.state[0];
  o.env.observation.height = o.state[1];
  std::filesystem::create_directories(o.out);
  vulkan::Context ctx({.device = o.device});
  if (o.dataset.empty()) {
    o.dataset = o.out / "dataset";
    o.split = "train";
    if (!std::filesystem::exists(o.dataset / "camera.json")) {
      spdlog::info("no --dataset: writing a synthetic one of the shipped mesh to {}", o.dataset.string());
      write_synthetic_dataset(ctx, {.mesh = default_mesh_path(), .out = o.dataset, .overwrite = true, .images = 32});
    }
  }
  const BopDataset all = BopDataset::open({.root = o.dataset, .split = o.split, .min_visib_fract = 0.5});
  if (all.objects().empty()) throw std::invalid_argument("bench env: the dataset has no object with a mesh");
  const std::vector<int> objects = o.objects.empty() ? std::vector<int>{all.objects().begin()->first} : o.objects;
  const BopDataset data = BopDataset::open({.root = o.dataset, .split = o.split, .objects = objects,
                                            .min_visib_fract = 0.5});
  const ObjectMeshes meshes = load_object_meshes(ctx, data, objects, o.lod,
                                                 std::max(o.env.frame.width, o.env.frame.height));
  size_t triangles = 0;
  for (const auto& [id, mesh] : meshes) triangles += mesh.triangle_count();
  spdlog::info("objects {} ({} triangles drawn in all); state {}x{}, reward frame {}x{}", fmt::join(objects, ", "),
               triangles, o.env.observation.width, o.env.observation.height, o.env.frame.width, o.env.frame.height);

  if (o.soak > 0) return soak(ctx, data, meshes, o);
  // With several objects, each also runs alone (its annotations of the same dataset, the same
  // mesh), so that the mixed rows can be compared with the same episode steps as one-object batches.
  const std::set<int> distinct(objects.begin(), objects.end());
  std::vector<std::vector<int>> runs{objects};
  if (distinct.size() > 1)
    for (int id : distinct) runs.push_back({id});
  std::vector<Row> rows;
  for (const std::vector<int>& run : runs) {
    ObjectMeshes run_meshes;
    for (int id : run) run_meshes.emplace(id, meshes.at(id));
    for (const std::string& scores : o.action_scores)
      for (const std::string& scoring : o.scoring)
        for (int b : o.envs)
          rows.push_back(measure(ctx, data, run_meshes, run, b, parse_action_scores(scores), scoring, o));
  }

  // The observation's two device-timed parts follow its column: the state's render and its
  // composition (envs/observation.h).
  fmt::print("\n{:>7} {:>5} {:>8} {:>8} {:>12} {:>10} {:>9} {:>11} {:>12} {:>15} {:>7}\n", "objects", "B", "scores",
             "scoring", "env steps/s", "ms/step", "render", "reductions", "observation", "(render/compose)", "other");
  nlohmann::json json{{"device", ctx.info().name}, {"objects", objects}, {"triangles", triangles},
                      {"state", {o.env.observation.width, o.env.observation.height}},
                      {"reward_frame", {o.env.frame.width, o.env.frame.height}},
                      {"action_scores_every", o.env.action_scores_every},
                      {"steps", o.steps}, {"rows", nlohmann::json::array()}};
  for (const Row& r : rows) {
    const std::string who = r.objects.size() > 1 ? "mixed" : std::to_string(r.objects[0]);
    fmt::print("{:>7} {:>5} {:>8} {:>8} {:>12.0f} {:>10.1f} {:>8.1f}% {:>10.1f}% {:>11.1f}% {:>15} {:>6.1f}%\n", who,
               r.envs, r.scores, r.scoring, r.steps_per_s, r.ms_per_step, 100 * r.render, 100 * r.reductions,
               100 * r.observation,
               fmt::format("{:.1f}% / {:.1f}%", 100 * r.state_render, 100 * r.state_composition), 100 * r.other);
    nlohmann::json episode_steps;
    for (const auto& [id, n] : r.episode_steps) episode_steps[std::to_string(id)] = n;
    json["rows"].push_back({{"objects", r.objects}, {"episode_steps", episode_steps}, {"envs", r.envs},
                            {"action_scores", r.scores}, {"scoring", r.scoring},
                            {"env_steps_per_s", r.steps_per_s},
                            {"ms_per_step", r.ms_per_step},
                            {"render_fraction", r.render}, {"reductions_fraction", r.reductions},
                            {"observation_fraction", r.observation},
                            {"state_render_fraction", r.state_render},
                            {"state_composition_fraction", r.state_composition}, {"other_fraction", r.other}});
  }
  if (distinct.size() > 1) json["mixed_vs_one_object"] = print_mixed_summary(rows);
  write_file_atomically(o.out / "bench_env.json", json.dump(2) + "\n");
  spdlog::info("wrote {}", (o.out / "bench_env.json").string());
}

}  // namespace

void add_bench_env_command(CLI::App& bench) {
  auto o = std::make_shared<BenchEnvOptions>();
  auto* cmd = bench.add_subcommand(
      "env", "Environment steps/s of the batched environment at several batch sizes, with the time "
             "split into render, reductions, observation and everything else");
  cmd->add_option("--dataset", o->dataset,
                  "BOP dataset (default: a synthetic dataset of the shipped mesh, written to OUT/dataset)");
  cmd->add_option("--split", o->split, "Split folder of --dataset")->capture_default_str();
  cmd->add_option("--object,--objects", o->objects,
                  "Object id(s) (default: the dataset's first); several fill every batch with a mix, and "
                  "each also runs alone for a comparison")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--envs", o->envs, "Batch sizes B (list)")->capture_default_str();
  cmd->add_option("--action-scores", o->action_scores,
                  "Teacher action scores per step (list of none, single, joint): a row for each")
      ->capture_default_str()->check(CLI::IsMember({"none", "single", "joint"}));
  cmd->add_option("--action-scores-every", o->env.action_scores_every,
                  "Score the teacher's actions at every k-th state of each episode only ([imitation] "
                  "label_every of training)")
      ->capture_default_str()->check(CLI::PositiveNumber);
  cmd->add_option("--scoring", o->scoring,
                  "Reward scoring (list of fused, general): the fused silhouette pass, or the general "
                  "rasteriser + reduction (the same numbers): a row for each")
      ->check(CLI::IsMember({"fused", "general"}))
      ->capture_default_str();
  cmd->add_option("--steps", o->steps, "Timed steps per batch size")->capture_default_str();
  cmd->add_option("--state", o->state, "State size W H (the shipped policies use 64 48)")
      ->expected(2)->capture_default_str()->check(CLI::Range(8, 1024));
  cmd->add_option("--lod", o->lod, "Mesh to draw: none, auto or a triangle count")->capture_default_str();
  cmd->add_option("--out", o->out, "Output folder (bench_env.json)")->capture_default_str();
  cmd->add_option("--device", o->device, "Vulkan device index or name");
  cmd->add_option("--soak", o->soak,
                  "Instead of the rows: step one environment (B = the first --envs, the first --action-scores) "
                  "for N environment steps and report the process memory at ten points (OUT/soak.json)")
      ->check(CLI::NonNegativeNumber);
  cmd->callback([o] { run_bench_env(*o); });
}

}  // namespace posefree::cli
