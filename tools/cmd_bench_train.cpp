// posefree bench train: the samples/s of training and where its time goes; with --nproc 1 2 ...
// the same run as 1, 2, ... data-parallel ranks on this machine, one after the other, side by
// side in one table with each one's time in communication (docs/distributed.md).
#include <chrono>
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
#include "train/trainer.h"
#include "tools/commands.h"
#include "tools/progress.h"
#include "tools/rank_launch.h"
#include "tools/train_options.h"

namespace posefree::cli {
namespace {

struct BenchTrainOptions {
  TrainOptions train;
  std::vector<int> nproc{1};  // rank counts to measure
};

// One configuration in this process, or this process's rank of it when launched: a warm-up
// iteration, the timed ones; rank 0 prints the figures and writes OUT/bench_train.json.
void measure(const TrainOptions& o) {
  TrainConfig config = config_of(o);
  config.run.eval_every = 0;  // iterations only: no evaluation, so nothing to stop early on
  config.run.patience = 0;
  const DistributedConfig distributed = distributed_config_from_environment();
  const bool root = distributed.rank == 0;
  quiet_unless_root(distributed);
  const BopDataset dataset = open_training_dataset(o.dataset, config);
  vulkan::Context ctx({.device = device_of_rank(o.device, distributed)});
  Trainer trainer(ctx, dataset, config, o.out, distributed);
  const IterationMetrics warm = trainer.iterate();  // allocations, first LOD and pipeline use
  const auto before = trainer.timings();
  const int iterations = std::max(1, o.iterations > 0 ? o.iterations : 2);
  std::optional<Progress> bar;
  if (root) bar.emplace(fmt::format("bench train ({} rank{})", distributed.world_size,
                                    distributed.world_size > 1 ? "s" : ""), size_t(iterations));
  const auto start = std::chrono::steady_clock::now();
  IterationMetrics last;
  for (int i = 0; i < iterations; ++i) {
    last = trainer.iterate();
    if (bar) bar->advance();
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!root) return;
  bar->finish();
  const auto& t = trainer.timings();
  const double env = t.env - before.env, inf = t.inference - before.inference, ppo = t.ppo - before.ppo,
               im = t.imitation - before.imitation, vt = t.vtrace - before.vtrace, total = env + inf + ppo + im + vt;
  const double communication = t.communication - before.communication;
  const double rollout_samples = double(t.rollout_samples - before.rollout_samples);
  const double update_samples = double(t.update_samples - before.update_samples);
  const double all_samples_per_s = double(last.samples - warm.samples) / wall;
  const bool imitation = config.imitation.iterations > 0;
  fmt::print("\n{} network, state {}x{}, {} environments, {} threads, {}, {} rank{}\n", config.network.backbone,
             config.env.observation.width, config.env.observation.height, config.env.num_envs, config.run.threads,
             imitation ? fmt::format("imitation ({} teacher action scores)", to_string(config.imitation.teacher))
                       : std::string("PPO"),
             distributed.world_size, distributed.world_size > 1 ? "s (the lines after the first: rank 0's own)" : "");
  if (distributed.world_size > 1)
    fmt::print("  all ranks: {:.0f} environment samples/s; communication {:.1f}% of the time ({:.3f} s per iteration)\n",
               all_samples_per_s, 100 * communication / wall, communication / iterations);
  fmt::print("  rollout: {:.0f} samples/s (environment + inference)\n", rollout_samples / (env + inf));
  fmt::print("  {} update: {:.0f} samples/s (forward + backward{})\n", imitation ? "imitation" : "PPO",
             update_samples / (ppo + im), distributed.world_size > 1 ? " + gradient averaging" : "");
  fmt::print("  overall: {:.0f} environment samples/s\n", rollout_samples / total);
  fmt::print("  time: environment {:.1f}%, policy inference {:.1f}%, PPO updates {:.1f}%, imitation updates {:.1f}%, "
             "V-trace updates {:.1f}%\n", 100 * env / total, 100 * inf / total, 100 * ppo / total, 100 * im / total,
             100 * vt / total);
  std::filesystem::create_directories(o.out);
  write_file_atomically(o.out / "bench_train.json",
                        nlohmann::json{{"backbone", config.network.backbone}, {"envs", config.env.num_envs},
                                       {"phase", imitation ? "imitation" : "ppo"},
                                       {"world_size", distributed.world_size},
                                       {"all_ranks_samples_per_s", all_samples_per_s},
                                       {"communication_fraction", communication / wall},
                                       {"communication_s_per_iteration", communication / iterations},
                                       {"rollout_samples_per_s", rollout_samples / (env + inf)},
                                       {"update_samples_per_s", update_samples / (ppo + im)},
                                       {"overall_samples_per_s", rollout_samples / total},
                                       {"env_fraction", env / total}, {"inference_fraction", inf / total},
                                       {"ppo_fraction", ppo / total}, {"imitation_fraction", im / total},
                                       {"vtrace_fraction", vt / total}}.dump(2) + '\n');
}

// Each --nproc count as that many local ranks of this command, and the table of all of them.
void run_bench_train(const BenchTrainOptions& o) {
  const bool launched = std::getenv("WORLD_SIZE") != nullptr;
  if (launched || o.nproc == std::vector<int>{1}) return measure(o.train);
  nlohmann::json rows = nlohmann::json::array();
  for (int n : o.nproc) {
    const auto out = o.train.out / fmt::format("ranks{}", n);
    launch_ranks(rank_command({"--nproc", "--out"}, {"--out", out.string()}), n,
                 fmt::format("bench train with {} ranks", n), "");
    std::ifstream in(out / "bench_train.json");
    rows.push_back(nlohmann::json::parse(in));
  }
  const double base = rows.front()["all_ranks_samples_per_s"].get<double>() / rows.front()["world_size"].get<int>();
  fmt::print("\n{:>5}  {:>16}  {:>8}  {:>9}  {:>14}  {:>13}\n", "ranks", "samples/s (all)", "speed-up", "per rank",
             "communication", "s / iteration");
  for (const auto& r : rows) {
    const int n = r["world_size"];
    const double all = r["all_ranks_samples_per_s"];
    fmt::print("{:>5}  {:>16.0f}  {:>7.2f}x  {:>9.0f}  {:>13.1f}%  {:>13.3f}\n", n, all, all / base, all / n,
               100 * r["communication_fraction"].get<double>(), r["communication_s_per_iteration"].get<double>());
  }
  fmt::print("(speed-up against {} rank{} scaled to one; communication: rank 0's time in collectives, waiting for "
             "slower ranks included)\n", rows.front()["world_size"].get<int>(),
             rows.front()["world_size"].get<int>() > 1 ? "s" : "");
  std::filesystem::create_directories(o.train.out);
  write_file_atomically(o.train.out / "bench_train.json", rows.dump(2) + '\n');
}

}  // namespace

void add_bench_train_command(CLI::App& bench) {
  auto o = std::make_shared<BenchTrainOptions>();
  o->train.out = "out/bench_train";
  auto* cmd = bench.add_subcommand("train", "Samples/s of training and where the time goes; --nproc 1 2: as 1 and 2 "
                                            "data-parallel ranks, side by side");
  add_common_options(cmd, o->train);
  cmd->add_option("--iterations", o->train.iterations, "Timed iterations (after one warm-up)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--nproc", o->nproc, "Rank counts to measure, one after the other (each on this machine)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->callback([o] { run_bench_train(*o); });
}

}  // namespace posefree::cli
