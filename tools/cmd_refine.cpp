// posefree refine: refines initial poses of a BOP dataset's objects and writes BOP results.
//   --method search: the batched search refiner (envs/search_refiner.h), which needs target
//   masks: rendered from the ground truth (--target render) or the dataset's mask files.
#include <chrono>
#include <filesystem>
#include <map>
#include <optional>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine/lod_fidelity.h"
#include "envs/batch_env.h"
#include "envs/bop_results.h"
#include "envs/episode_source.h"
#include "envs/pose_metrics.h"
#include "envs/search_refiner.h"
#include "train/trainer.h"
#include "tools/commands.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

struct RefineOptions {
  std::string method = "search";
  std::filesystem::path checkpoint;  // --method policy
  std::filesystem::path dataset;
  std::string split = "test";
  std::vector<int> objects;
  double min_visib = 0.0;
  std::string init = "noise";  // "noise" or a BOP results CSV
  uint64_t seed = 0;
  std::filesystem::path out;
  size_t max_poses = 0;  // 0: all
  std::filesystem::path trajectory_dir;  // step_XXX.csv per step when set
  std::string target = "render";
  std::string box = "target";  // --method policy: the state's box channel
  std::string candidates = "joint";
  std::string lod = "auto";
  std::string device;
  SearchConfig search;
};

// Per-object accumulators of the printed summary.
struct Summary {
  int n = 0;
  double iou0 = 0, iou = 0, proj0 = 0, proj = 0, steps = 0, seconds = 0;
};

std::vector<BopResult> results_at(const std::vector<EpisodeStart>& starts,
                                  const std::vector<SearchResult>& refined, size_t step,
                                  const std::map<std::pair<int, int>, double>& image_seconds) {
  std::vector<BopResult> out;
  for (size_t i = 0; i < starts.size(); ++i) {
    const BopAnnotation& a = *starts[i].annotation;
    const auto& traj = refined[i].trajectory;
    out.push_back({.scene_id = a.scene_id, .im_id = a.im_id, .obj_id = a.obj_id,
                   .score = step + 1 >= traj.size() ? refined[i].iou : 0.0,
                   .pose = traj[std::min(step, traj.size() - 1)],
                   .time_s = image_seconds.at({a.scene_id, a.im_id})});
  }
  return out;
}

void run_refine(const RefineOptions& o) {
  if (o.method != "search" && o.method != "policy")
    throw std::invalid_argument("refine: --method is search or policy, not '" + o.method + "'");
  if (o.method == "policy" && o.checkpoint.empty())
    throw std::invalid_argument("refine: --method policy needs --checkpoint RUN/checkpoint.pt (from posefree train)");
  const BopDataset dataset = BopDataset::open(
      {.root = o.dataset, .split = o.split, .objects = o.objects, .min_visib_fract = o.min_visib});
  const auto annotations = dataset.annotations();
  if (annotations.empty())
    throw std::invalid_argument(fmt::format("refine: no annotations in {} split '{}' after the "
                                            "filters (objects, --min-visib {})", o.dataset.string(), o.split, o.min_visib));
  std::vector<EpisodeStart> starts =
      o.init == "noise" ? noisy_starts(annotations, InitNoiseConfig{}, o.seed)
                        : starts_from_results(annotations, read_bop_results(o.init));
  if (starts.empty())
    throw std::invalid_argument("refine: " + o.init + " holds no estimate for the dataset's objects");
  if (o.max_poses > 0 && starts.size() > o.max_poses) starts.resize(o.max_poses);
  const TargetSource target = parse_target_source(o.target);
  SearchConfig cfg = o.search;
  if (o.candidates != "joint" && o.candidates != "single")
    throw std::invalid_argument("refine: --candidates is joint or single, not " + o.candidates);
  cfg.joint = o.candidates == "joint";

  std::map<int, std::vector<size_t>> by_object;
  for (size_t i = 0; i < starts.size(); ++i) by_object[starts[i].annotation->obj_id].push_back(i);

  vulkan::Context ctx({.device = o.device});
  std::vector<SearchResult> refined(starts.size());
  std::vector<double> seconds_of(starts.size());
  std::map<int, Summary> summary;
  for (const auto& [obj_id, indices] : by_object) {
    const BopObjectInfo& object = dataset.objects().at(obj_id);
    const Mesh full = load_mesh(object.model);
    const LodChoice lod = make_lod(ctx, full, o.lod, std::max(cfg.frame.width, cfg.frame.height));
    std::vector<std::shared_ptr<const Image8>> masks;
    std::vector<SearchEpisode> episodes;
    for (size_t i : indices) {
      const BopAnnotation& a = *starts[i].annotation;
      SearchEpisode e{.target = {.K = dataset.image_of(a).K}, .initial = starts[i].initial};
      if (target == TargetSource::kRender) {
        e.target.pose = a.pose;
      } else {
        const auto& path = target == TargetSource::kMaskVisib ? a.mask_visib : a.mask;
        if (path.empty())
          throw std::invalid_argument(fmt::format("refine: scene {} image {} object {} has no {} file; "
                                                  "use --target render", a.scene_id, a.im_id, obj_id, o.target));
        masks.push_back(std::make_shared<const Image8>(read_image(path, 1)));
        e.target.mask = {masks.back()->pixels, masks.back()->width, masks.back()->height};
      }
      episodes.push_back(e);
    }
    std::optional<Progress> bar;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<SearchResult> results;
    if (o.method == "search") {
      results = refine_by_search(ctx, lod.mesh, episodes, cfg, [&](int step, int steps, int) {
        if (!bar) bar.emplace(fmt::format("object {} ({} poses)", obj_id, episodes.size()), size_t(steps));
        bar->advance(step == 0 ? 0 : 1);
      });
    } else {
      std::vector<EpisodeStart> group;
      for (size_t i : indices) group.push_back(starts[i]);
      size_t reported = 0;
      bar.emplace(fmt::format("object {} ({} poses)", obj_id, group.size()), group.size());
      results = refine_with_policy(ctx, dataset, group, o.checkpoint, cfg.steps, target,
                                   parse_box_source(o.box), [&](int done, int) {
        bar->advance(size_t(done) - reported);
        reported = size_t(done);
      });
    }
    if (bar) bar->finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    const auto model = ModelPoints::of(object);
    const auto points = model.points();
    Summary& s = summary[obj_id];
    s.seconds = seconds;
    for (size_t k = 0; k < indices.size(); ++k) {
      const size_t i = indices[k];
      refined[i] = results[k];
      seconds_of[i] = seconds / double(indices.size());
      const BopAnnotation& a = *starts[i].annotation;
      const Intrinsics& K = dataset.image_of(a).K;
      ++s.n;
      s.iou0 += results[k].iou_initial;
      s.iou += results[k].iou;
      s.proj0 += proj2d_error(points, starts[i].initial, a.pose, K) < 5.0;
      s.proj += proj2d_error(points, results[k].pose, a.pose, K) < 5.0;
      s.steps += results[k].steps;
    }
  }

  fmt::print("\n{:>6} {:>6} {:>17} {:>22} {:>10} {:>14}\n", "object", "poses", "mean IoU",
             "Proj.2D@5px (%)", "mean steps", "ms/image/step");
  Summary all;
  for (const auto& [obj_id, s] : summary) {
    fmt::print("{:>6} {:>6} {:>7.3f} -> {:>6.3f} {:>9.1f} -> {:>9.1f} {:>10.1f} {:>14.2f}\n", obj_id, s.n,
               s.iou0 / s.n, s.iou / s.n, 100 * s.proj0 / s.n, 100 * s.proj / s.n, s.steps / s.n,
               1000 * s.seconds / s.n / std::max(1, cfg.steps));
    all.n += s.n, all.iou0 += s.iou0, all.iou += s.iou, all.proj0 += s.proj0, all.proj += s.proj,
        all.steps += s.steps, all.seconds += s.seconds;
  }
  fmt::print("{:>6} {:>6} {:>7.3f} -> {:>6.3f} {:>9.1f} -> {:>9.1f} {:>10.1f} {:>14.2f}\n", "all", all.n,
             all.iou0 / all.n, all.iou / all.n, 100 * all.proj0 / all.n, 100 * all.proj / all.n,
             all.steps / all.n, 1000 * all.seconds / all.n / std::max(1, cfg.steps));
  // BOP's time is per image, the same for all its estimates.
  std::map<std::pair<int, int>, double> image_seconds;
  for (size_t i = 0; i < starts.size(); ++i)
    image_seconds[{starts[i].annotation->scene_id, starts[i].annotation->im_id}] += seconds_of[i];
  const size_t last = size_t(cfg.steps);
  write_bop_results(o.out, results_at(starts, refined, last, image_seconds));
  if (!o.trajectory_dir.empty()) {
    std::filesystem::create_directories(o.trajectory_dir);
    for (size_t step = 0; step <= last; ++step)
      write_bop_results(o.trajectory_dir / fmt::format("step_{:03d}.csv", step),
                        results_at(starts, refined, step, image_seconds));
  }

  spdlog::info("wrote {} estimates to {}{}", starts.size(), o.out.string(),
               o.trajectory_dir.empty() ? "" : " and one results file per step to " + o.trajectory_dir.string());
}

}  // namespace

void add_refine_command(CLI::App& app) {
  auto o = std::make_shared<RefineOptions>();
  auto* cmd = app.add_subcommand(
      "refine",
      "Refine initial poses of a BOP dataset's objects and write BOP results (CSV). "
      "Accuracy with the ground truth is printed per object (IoU in the reward frame, Proj.2D@5px).");
  cmd->add_option("--method", o->method,
                  "search: greedy batched search over the discrete actions; policy: a trained policy "
                  "(--checkpoint), greedy")->capture_default_str();
  cmd->add_option("--checkpoint", o->checkpoint, "RUN/checkpoint.pt of posefree train (--method policy)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--dataset", o->dataset, "BOP dataset folder (models/, SPLIT/)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o->split, "Split folder under the dataset")->capture_default_str();
  cmd->add_option("--objects", o->objects, "Object ids to refine (default: all with a mesh)")->delimiter(',');
  cmd->add_option("--min-visib", o->min_visib, "Keep instances with visib_fract at least this")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--init", o->init,
                  "Initial poses: 'noise' (ground truth + the paper's noise, from --seed) or a BOP "
                  "results CSV (e.g. another method's estimates)")->capture_default_str();
  cmd->add_option("--seed", o->seed, "Seed of the initial-pose noise")->capture_default_str();
  cmd->add_option("--steps", o->search.steps, "Maximum refinement steps")->capture_default_str()->check(CLI::NonNegativeNumber);
  cmd->add_option("--out", o->out, "Results CSV to write (BOP format; score = final IoU)")->required();
  cmd->add_option("--max-poses", o->max_poses, "Refine only the first N poses (0: all), for quick runs")
      ->capture_default_str();
  cmd->add_option("--trajectory-dir", o->trajectory_dir,
                  "Also write the poses after each step as DIR/step_000.csv, step_001.csv, ...");
  cmd->add_option("--target", o->target,
                  "Target masks: render (from the ground-truth poses), mask_visib or mask (files)")->capture_default_str();
  cmd->add_option("--box", o->box,
                  "--method policy: the state's box channel: target (the target mask's box, i.e. a 2D "
                  "detection; as in training) or initial (the initial pose's box, the paper's test time)")
      ->capture_default_str()->check(CLI::IsMember({"target", "initial"}));
  cmd->add_option("--candidates", o->candidates,
                  "joint: all 169 (rotation, translation) pairs per step; single: the 24 single ops")->capture_default_str();
  cmd->add_option("--frame-width", o->search.frame.width, "Reward-frame raster width")->capture_default_str();
  cmd->add_option("--frame-height", o->search.frame.height, "Reward-frame raster height")->capture_default_str();
  cmd->add_option("--lod", o->lod, "Mesh for the masks: none, auto or a triangle count")->capture_default_str();
  cmd->add_option("--device", o->device, "Vulkan device index or name (default: POSEFREE_DEVICE, else best)");
  cmd->callback([o] { run_refine(*o); });
}

}  // namespace posefree::cli
