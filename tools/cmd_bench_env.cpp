// posefree bench env: environment steps per second of the batched environment, with the time of
// a step split into the reward frame's render and reductions (device timestamps), the state
// (render at the zoom, export, composition: wall time) and everything else; optionally with the
// teacher's action scores on (--action-scores) and with episodes of several objects in every
// batch (--objects).
#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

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
  EnvConfig env;
};

struct Row {
  int envs = 0;
  std::string scores, scoring;
  double steps_per_s = 0, ms_per_step = 0, render = 0, reductions = 0, observation = 0, other = 0;
};

Row measure(vulkan::Context& ctx, const BopDataset& data, const ObjectMeshes& meshes, int envs,
            ActionScores scores, const std::string& scoring, const BenchEnvOptions& o) {
  EnvConfig config = o.env;
  config.num_envs = envs;
  config.action_scores = scores;
  config.frame.fused = scoring == "fused";
  BatchEnv env(ctx, data, meshes, EpisodeSource::noisy_ground_truth(data.annotations()), config);
  env.reset(config.seed);
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> pick(0, kNumDiscreteActions - 1);
  std::vector<DiscreteAction> actions(envs);
  auto step = [&] {
    for (auto& a : actions) a = {pick(rng), pick(rng)};
    env.step(actions);
  };
  for (int i = 0; i < o.warmup; ++i) step();
  const EnvTimings before = env.timings();
  Progress bar(fmt::format("B = {}, action scores {}, {} scoring", envs, to_string(scores), scoring),
               size_t(o.steps));
  for (int i = 0; i < o.steps; ++i) {
    step();
    bar.advance();
  }
  bar.finish();
  const EnvTimings& t = env.timings();
  const double total = t.total - before.total;
  Row r{.envs = envs, .scores = to_string(scores), .scoring = scoring};
  r.ms_per_step = 1000 * total / o.steps;
  r.steps_per_s = double(envs) * o.steps / total;
  r.render = (t.render - before.render) / total;
  r.reductions = (t.reductions - before.reductions) / total;
  r.observation = (t.observation - before.observation) / total;
  r.other = 1.0 - r.render - r.reductions - r.observation;
  return r;
}

void run_bench_env(BenchEnvOptions o) {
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

  std::vector<Row> rows;
  for (const std::string& scores : o.action_scores)
    for (const std::string& scoring : o.scoring)
      for (int b : o.envs) rows.push_back(measure(ctx, data, meshes, b, parse_action_scores(scores), scoring, o));

  fmt::print("\n{:>5} {:>8} {:>8} {:>12} {:>10} {:>9} {:>11} {:>12} {:>7}\n", "B", "scores", "scoring",
             "env steps/s", "ms/step", "render", "reductions", "observation", "other");
  nlohmann::json json{{"device", ctx.info().name}, {"objects", objects},
                      {"triangles", triangles}, {"steps", o.steps}, {"rows", nlohmann::json::array()}};
  for (const Row& r : rows) {
    fmt::print("{:>5} {:>8} {:>8} {:>12.0f} {:>10.1f} {:>8.1f}% {:>10.1f}% {:>11.1f}% {:>6.1f}%\n", r.envs, r.scores,
               r.scoring, r.steps_per_s, r.ms_per_step, 100 * r.render, 100 * r.reductions, 100 * r.observation, 100 * r.other);
    json["rows"].push_back({{"envs", r.envs}, {"action_scores", r.scores}, {"scoring", r.scoring},
                            {"env_steps_per_s", r.steps_per_s},
                            {"ms_per_step", r.ms_per_step},
                            {"render_fraction", r.render}, {"reductions_fraction", r.reductions},
                            {"observation_fraction", r.observation}, {"other_fraction", r.other}});
  }
  std::ofstream(o.out / "bench_env.json") << json.dump(2) << "\n";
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
                  "Object id(s) (default: the dataset's first); several fill every batch with a mix")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--envs", o->envs, "Batch sizes B (list)")->capture_default_str();
  cmd->add_option("--action-scores", o->action_scores,
                  "Teacher action scores per step (list of none, single, joint): a row for each")
      ->capture_default_str()->check(CLI::IsMember({"none", "single", "joint"}));
  cmd->add_option("--scoring", o->scoring,
                  "Reward scoring (list of fused, general): the fused silhouette pass, or the general "
                  "rasteriser + reduction (the same numbers): a row for each")
      ->check(CLI::IsMember({"fused", "general"}))
      ->capture_default_str();
  cmd->add_option("--steps", o->steps, "Timed steps per batch size")->capture_default_str();
  cmd->add_option("--lod", o->lod, "Mesh to draw: none, auto or a triangle count")->capture_default_str();
  cmd->add_option("--out", o->out, "Output folder (bench_env.json)")->capture_default_str();
  cmd->add_option("--device", o->device, "Vulkan device index or name");
  cmd->callback([o] { run_bench_env(*o); });
}

}  // namespace posefree::cli
