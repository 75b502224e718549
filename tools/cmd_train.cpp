// posefree train: a training run (train/trainer.h) with a progress bar, a machine-readable log,
// atomic checkpoints, --resume, and training-curve plots; --nproc N runs it as N data-parallel
// ranks.
#include <filesystem>
#include <fstream>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/vk/context.h"
#include "train/data_split.h"
#include "train/distributed_config.h"
#include "train/metrics_log.h"
#include "train/trainer.h"
#include "tools/commands.h"
#include "tools/plot.h"
#include "tools/progress.h"
#include "tools/rank_launch.h"
#include "tools/train_options.h"

namespace posefree::cli {
namespace {

// Curves from RUN/metrics.jsonl: training (final IoU, goal rate, return) and the evaluations'
// accuracy (of the validation block where the run has one, else of the held-out images).
void write_curves(const std::filesystem::path& run) {
  plot::Series iou{"final IoU of episodes", {}, {}}, goal{"goal rate", {}, {}}, ret{"episode return", {}, {}};
  plot::Series proj{"refined Proj.2D@5px (%)", {}, {}}, add{"refined ADD(-S)@0.1d (%)", {}, {}};
  plot::Series proj0{"initial Proj.2D@5px (%)", {}, {}}, add0{"initial ADD(-S)@0.1d (%)", {}, {}};
  std::string evaluated = "held-out";
  std::ifstream in(run / "metrics.jsonl");
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    const auto j = upgrade_metrics_line(nlohmann::json::parse(line));
    const double it = j["iteration"];
    iou.x.push_back(it), iou.y.push_back(j["charts/final_iou"]);
    goal.x.push_back(it), goal.y.push_back(j["charts/goal_rate"]);
    ret.x.push_back(it), ret.y.push_back(j["charts/episodic_return"]);
    if (j.contains("eval/n")) {
      evaluated = j.value("eval/set", "held-out");
      proj.x.push_back(it), proj.y.push_back(j["eval/proj2d_5px"]);
      add.x.push_back(it), add.y.push_back(j["eval/add_0.1d"]);
      proj0.x.push_back(it), proj0.y.push_back(j["eval/proj2d_5px_initial"]);
      add0.x.push_back(it), add0.y.push_back(j["eval/add_0.1d_initial"]);
    }
  }
  if (iou.x.size() < 2) return;
  plot::write_chart({"Training episodes", "iteration", "IoU / rate", false, false, {iou, goal}}, run / "curves.png");
  plot::write_chart({"Training return", "iteration", "return", false, false, {ret}}, run / "return.png");
  if (proj.x.size() >= 2)
    plot::write_chart({fmt::format("Accuracy on the {} images (greedy policy)", evaluated), "iteration",
                       "accuracy (%)", false, false, {proj, add, proj0, add0}}, run / "heldout.png");
}

void run_train(const TrainOptions& o) {
  const TrainConfig config = config_of(o);
  const DistributedConfig distributed = distributed_config_from_environment();
  if (o.nproc > 1)
    return launch_local_ranks("train", o.nproc, distributed, o.out.string(),
                              "; --resume continues from the last checkpoint");
  const bool root = distributed.rank == 0;
  quiet_unless_root(distributed);
  const BopDataset dataset = open_training_dataset(o.dataset, config);
  vulkan::Context ctx({.device = device_of_rank(o.device, distributed)});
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
                   m.evaluated ? fmt::format("; {} IoU {:.3f} (initial {:.3f}), Proj.2D@5px {:.1f}% ({:.1f}%), "
                                             "ADD@0.1d {:.1f}% ({:.1f}%){}", m.eval_set, h.iou, h.iou_initial,
                                             h.proj2d_5px, h.proj2d_5px_initial, h.add_01d, h.add_01d_initial,
                                             m.best ? ", the best so far" : "")
                               : "");
    }
    if (m.iteration % config.run.checkpoint_every == 0 && !m.last) write_curves(o.out);  // the last: below
  });
  if (!root) return;
  if (bar) bar->finish();
  write_curves(o.out);
  spdlog::info("run in {}: checkpoint.pt (resumes), policy.pt (refines){}, metrics.jsonl, config.toml, curves.png, "
               "heldout.png", o.out.string(),
               config.run.validation_fraction > 0 ? ", best_policy.pt (the best on the validation block)" : "");
}

}  // namespace

void add_train_command(CLI::App& app) {
  auto o = std::make_shared<TrainOptions>();
  auto* cmd = app.add_subcommand(
      "train", "Train a refinement policy on the objects of a BOP dataset (one policy for all of run.objects): "
               "optionally imitation of the mask-search teacher first, then PPO + V-trace value updates; "
               "the held-out images (or a validation block: run.validation_fraction) are evaluated every "
               "run.eval_every iterations");
  add_common_options(cmd, *o);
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

}  // namespace posefree::cli
