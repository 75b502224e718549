// posefree train: a training run (train/trainer.h) with a progress bar, a machine-readable log,
// atomic checkpoints, --resume, and training-curve plots. posefree bench train: where the time
// of training goes.
#include <filesystem>
#include <fstream>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "engine/vk/context.h"
#include "train/data_split.h"
#include "train/distributed_config.h"
#include "train/local_ranks.h"
#include "train/trainer.h"
#include "tools/commands.h"
#include "tools/plot.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

struct TrainOptions {
  std::filesystem::path config, dataset, out = "out/train";
  std::string split;  // overrides the config's run.split when set
  int iterations = 0;  // overrides run.iterations when given (positive: CLI::PositiveNumber)
  double minutes = 0;  // overrides run.minutes when given
  bool resume = false;
  std::string device;
  int nproc = 1;  // local ranks to start (docs/distributed.md)
};

TrainConfig config_of(const TrainOptions& o) {
  TrainConfig c = o.config.empty() ? TrainConfig{} : load_train_config(o.config);
  if (!o.split.empty()) c.run.split = o.split;
  if (o.iterations > 0) c.run.iterations = o.iterations;
  if (o.minutes > 0) c.run.minutes = o.minutes;
  validate(c);
  return c;
}

// Curves from RUN/metrics.jsonl: training (final IoU, goal rate, return) and held-out accuracy.
void write_curves(const std::filesystem::path& run) {
  plot::Series iou{"final IoU of episodes", {}, {}}, goal{"goal rate", {}, {}}, ret{"episode return", {}, {}};
  plot::Series proj{"held-out Proj.2D@5px (%)", {}, {}}, add{"held-out ADD(-S)@0.1d (%)", {}, {}};
  plot::Series proj0{"initial Proj.2D@5px (%)", {}, {}}, add0{"initial ADD(-S)@0.1d (%)", {}, {}};
  std::ifstream in(run / "metrics.jsonl");
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    const auto j = nlohmann::json::parse(line);
    const double it = j["iteration"];
    iou.x.push_back(it), iou.y.push_back(j["final_iou"]);
    goal.x.push_back(it), goal.y.push_back(j["goal_rate"]);
    ret.x.push_back(it), ret.y.push_back(j["episode_return"]);
    if (j.contains("heldout")) {
      const auto& h = j["heldout"];
      proj.x.push_back(it), proj.y.push_back(h["proj2d_5px"]);
      add.x.push_back(it), add.y.push_back(h["add_0.1d"]);
      proj0.x.push_back(it), proj0.y.push_back(h["proj2d_5px_initial"]);
      add0.x.push_back(it), add0.y.push_back(h["add_0.1d_initial"]);
    }
  }
  if (iou.x.size() < 2) return;
  plot::write_chart({"Training episodes", "iteration", "IoU / rate", false, false, {iou, goal}}, run / "curves.png");
  plot::write_chart({"Training return", "iteration", "return", false, false, {ret}}, run / "return.png");
  if (proj.x.size() >= 2)
    plot::write_chart({"Held-out accuracy (greedy policy)", "iteration", "accuracy (%)", false, false,
                       {proj, add, proj0, add0}}, run / "heldout.png");
}

// --nproc N: this command again as N ranks on this machine, with torchrun's variables.
void launch_ranks(const TrainOptions& o) {
  std::vector<std::string> argv;
  const std::vector<std::string> own = own_command_line();
  for (size_t i = 0; i < own.size(); ++i) {
    if (own[i] == "--nproc") ++i;  // and its value
    else if (own[i].rfind("--nproc=", 0) != 0) argv.push_back(own[i]);
  }
  spdlog::info("starting {} ranks on this machine (rank 0 writes {})", o.nproc, o.out.string());
  const RankExits exits = run_local_ranks(argv, o.nproc);
  std::vector<std::string> failed;
  for (size_t r = 0; r < exits.codes.size(); ++r)
    if (exits.codes[r] != 0)
      failed.push_back(fmt::format("rank {} exited with status {}{}", r, exits.codes[r],
                                   exits.codes[r] > 128 ? fmt::format(" (signal {})", exits.codes[r] - 128) : ""));
  if (!failed.empty())
    throw std::runtime_error(fmt::format("train --nproc {}: {} (their errors are above; --resume continues from "
                                         "the last checkpoint)", o.nproc, fmt::join(failed, ", ")));
}

// The Vulkan device of a rank: --device or POSEFREE_DEVICE when given; with several ranks on a
// machine of several GPUs, GPU LOCAL_RANK modulo their number; else the default choice.
std::string device_of_rank(const TrainOptions& o, const DistributedConfig& d) {
  if (!o.device.empty() || d.world_size == 1 || std::getenv("POSEFREE_DEVICE")) return o.device;
  std::vector<uint32_t> gpus;
  for (const auto& info : vulkan::list_devices())
    if (info.type == "discrete" || info.type == "integrated") gpus.push_back(info.index);
  return gpus.empty() ? std::string() : std::to_string(gpus[size_t(d.local_rank) % gpus.size()]);
}

void run_train(const TrainOptions& o) {
  const TrainConfig config = config_of(o);
  const DistributedConfig distributed = distributed_config_from_environment();
  if (o.nproc > 1) {
    if (distributed.world_size > 1)
      throw std::invalid_argument("train: --nproc starts ranks itself; it cannot run inside a launched rank "
                                  "(WORLD_SIZE is set): drop --nproc under torchrun or srun");
    return launch_ranks(o);
  }
  const bool root = distributed.rank == 0;
  if (!root) spdlog::set_level(spdlog::level::warn);  // one rank tells the run's story
  const BopDataset dataset = open_training_dataset(o.dataset, config);
  vulkan::Context ctx({.device = device_of_rank(o, distributed)});
  Trainer trainer(ctx, dataset, config, o.out, distributed);
  std::optional<Progress> bar;
  trainer.train(o.resume, [&](const IterationMetrics& m) {
    if (!root) return;
    // Started after the first iteration, so that the rate and ETA count iterations of this process
    // (not its set-up); the label says which iterations the bar counts.
    // A resumed run whose first iteration is its last gets no bar.
    if (bar) bar->advance();
    else if (!m.last)
      bar.emplace(fmt::format("train (iterations {}-{}{})", m.iteration + 1, config.run.iterations,
                              config.run.minutes > 0 ? fmt::format(", or {} min", config.run.minutes) : ""),
                  size_t(config.run.iterations - m.iteration),
                  config.run.minutes > 0 ? 60 * config.run.minutes - m.elapsed_s : 0.0);
    if (m.evaluated || m.last) {
      std::fputc('\n', stderr);
      const HeldOut& h = m.heldout;
      spdlog::info("iteration {} ({}): episode return {:.2f}, final IoU {:.3f}, goal {:.0f}%, {:.0f} samples/s{}{}",
                   m.iteration, m.phase, m.episode_return, m.final_iou, 100 * m.goal_rate, m.samples_per_s,
                   m.phase == "imitation" ? fmt::format(", teacher agreement {:.0f}% / {:.0f}%",
                                                        100 * m.agreement_rotation, 100 * m.agreement_translation)
                                          : "",
                   m.evaluated ? fmt::format("; held-out IoU {:.3f} (initial {:.3f}), Proj.2D@5px {:.1f}% ({:.1f}%), "
                                             "ADD@0.1d {:.1f}% ({:.1f}%)", h.iou, h.iou_initial, h.proj2d_5px,
                                             h.proj2d_5px_initial, h.add_01d, h.add_01d_initial)
                               : "");
    }
    if (m.iteration % config.run.checkpoint_every == 0 && !m.last) write_curves(o.out);  // the last: below
  });
  if (!root) return;
  if (bar) bar->finish();
  write_curves(o.out);
  spdlog::info("run in {}: checkpoint.pt (resumes), policy.pt (refines), metrics.jsonl, config.toml, curves.png, heldout.png", o.out.string());
}

void run_bench_train(const TrainOptions& o) {
  TrainConfig config = config_of(o);
  config.run.eval_every = 0;
  const BopDataset dataset = open_training_dataset(o.dataset, config);
  vulkan::Context ctx({.device = o.device});
  Trainer trainer(ctx, dataset, config, o.out);
  trainer.iterate();  // warm-up: allocations, first LOD and pipeline use
  const auto before = trainer.timings();
  const int iterations = std::max(1, o.iterations > 0 ? o.iterations : 2);
  Progress bar("bench train", size_t(iterations));
  for (int i = 0; i < iterations; ++i) {
    trainer.iterate();
    bar.advance();
  }
  bar.finish();
  const auto& t = trainer.timings();
  const double env = t.env - before.env, inf = t.inference - before.inference, ppo = t.ppo - before.ppo,
               im = t.imitation - before.imitation, vt = t.vtrace - before.vtrace, total = env + inf + ppo + im + vt;
  const double rollout_samples = double(t.rollout_samples - before.rollout_samples);
  const double update_samples = double(t.update_samples - before.update_samples);
  const bool imitation = config.imitation.iterations > 0;
  fmt::print("\n{} network, state {}x{}, {} environments, {} threads, {}\n", config.network.backbone,
             config.env.observation.width, config.env.observation.height, config.env.num_envs, config.run.threads,
             imitation ? fmt::format("imitation ({} teacher action scores)", to_string(config.imitation.teacher))
                       : std::string("PPO"));
  fmt::print("  rollout: {:.0f} samples/s (environment + inference)\n", rollout_samples / (env + inf));
  fmt::print("  {} update: {:.0f} samples/s (forward + backward)\n", imitation ? "imitation" : "PPO",
             update_samples / (ppo + im));
  fmt::print("  overall: {:.0f} environment samples/s\n", rollout_samples / total);
  fmt::print("  time: environment {:.1f}%, policy inference {:.1f}%, PPO updates {:.1f}%, imitation updates {:.1f}%, "
             "V-trace updates {:.1f}%\n", 100 * env / total, 100 * inf / total, 100 * ppo / total, 100 * im / total,
             100 * vt / total);
  std::filesystem::create_directories(o.out);
  write_file_atomically(o.out / "bench_train.json",
                        nlohmann::json{{"backbone", config.network.backbone}, {"envs", config.env.num_envs},
                        {"phase", imitation ? "imitation" : "ppo"},
                        {"rollout_samples_per_s", rollout_samples / (env + inf)},
                        {"update_samples_per_s", update_samples / (ppo + im)},
                        {"overall_samples_per_s", rollout_samples / total},
                        {"env_fraction", env / total}, {"inference_fraction", inf / total},
                        {"ppo_fraction", ppo / total}, {"imitation_fraction", im / total},
                        {"vtrace_fraction", vt / total}}.dump(2) + '\n');
}

void add_common(CLI::App* cmd, TrainOptions& o) {
  cmd->add_option("--config", o.config, "TOML configuration (default: built-in CPU defaults; see train/config.h)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--dataset", o.dataset, "BOP dataset folder")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o.split, "Split folder (overrides run.split)");
  cmd->add_option("--out", o.out, "Run folder")->capture_default_str();
  cmd->add_option("--device", o.device, "Vulkan device index or name");
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto o = std::make_shared<TrainOptions>();
  auto* cmd = app.add_subcommand(
      "train", "Train a refinement policy on the objects of a BOP dataset (one policy for all of run.objects): "
               "optionally imitation of the mask-search teacher first, then PPO + V-trace value updates; "
               "held-out images are evaluated every run.eval_every iterations");
  add_common(cmd, *o);
  cmd->add_option("--iterations", o->iterations, "Overrides run.iterations")->check(CLI::PositiveNumber);
  cmd->add_option("--minutes", o->minutes,
                  "Overrides run.minutes: stop after the iteration that reaches this wall time (resumed time "
                  "included), evaluated and checkpointed")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--resume", o->resume, "Continue from OUT/checkpoint.pt");
  cmd->add_option("--nproc", o->nproc,
                  "Data-parallel ranks to start on this machine (docs/distributed.md); under torchrun or srun, "
                  "leave it out: RANK, WORLD_SIZE, MASTER_ADDR and MASTER_PORT are read")
      ->check(CLI::PositiveNumber);
  cmd->callback([o] { run_train(*o); });
}

void add_bench_train_command(CLI::App& bench) {
  auto o = std::make_shared<TrainOptions>();
  o->out = "out/bench_train";
  auto* cmd = bench.add_subcommand("train", "Rollout and update samples/s of training, and where the time goes");
  add_common(cmd, *o);
  cmd->add_option("--iterations", o->iterations, "Timed iterations (after one warm-up)")
      ->check(CLI::PositiveNumber);
  cmd->callback([o] { run_bench_train(*o); });
}

}  // namespace posefree::cli
