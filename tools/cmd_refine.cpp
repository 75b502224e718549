// posefree refine: refines initial poses of a BOP dataset's objects and writes BOP results.
//   --method search: the batched search refiner (envs/search_refiner.h); --method policy: a
//   trained policy (train/policy_refiner.h). Both need target masks: rendered from the ground
//   truth (--target render) or mask files. On data without ground truth (no scene_gt.json: a
//   user's own frames) the instances are the estimates of --init and their masks are matched to
//   them by box (envs/instance_masks.h): the split's own mask files or --masks DIR. With
//   --detections (a segmentation's BOP/COCO detections) the estimates of --init are refined
//   against their matched detections' masks, the other detections counting as regions that may
//   hide them (envs/detection_targets.h), no ground truth read even where there is one; a pose is
//   returned refined only where its score beats its start's by --accept-margin. A policy's poses
//   are scored for that rule exactly as the search's are (score_as_search).
#include <chrono>
#include <filesystem>
#include <map>
#include <optional>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "envs/batch_env.h"
#include "envs/bop_results.h"
#include "envs/detection_targets.h"
#include "envs/episode_source.h"
#include "envs/object_meshes.h"
#include "envs/search_refiner.h"
#include "train/distributed_config.h"
#include "train/policy_refiner.h"
#include "train/rank_group.h"
#include "tools/commands.h"
#include "tools/progress.h"
#include "tools/rank_launch.h"
#include "tools/refine_batches.h"
#include "tools/refine_inputs.h"
#include "tools/refine_options.h"
#include "tools/refine_parts.h"
#include "tools/refine_summary.h"
#include "tools/shipped_assets.h"

namespace posefree::cli {
namespace {

// The start prior with --detections, chosen on the first 70 % of the LM-O sample's frames with
// real estimates and detections (docs/refining_your_data.md): weaker priors let the search follow
// the masks' errors, and the poses get worse on average.
constexpr StartPrior kDetectionPrior{.per_degree = 0.005, .per_pixel = 0.005, .per_depth_percent = 0.01};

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

// What decides a run's results, for --resume to check: the options and the files read.
nlohmann::json run_description(const RefineOptions& o) {
  namespace fs = std::filesystem;
  const auto file = [](const fs::path& p) -> nlohmann::json {
    if (p.empty()) return nullptr;
    return {{"path", fs::absolute(p).string()}, {"bytes", fs::file_size(p)},
            {"modified", fs::last_write_time(p).time_since_epoch().count()}};
  };
  return {{"method", o.method}, {"checkpoint", file(o.checkpoint)}, {"dataset", fs::absolute(o.dataset).string()},
          {"split", o.split}, {"objects", o.objects}, {"min_visib", o.min_visib}, {"heldout_of", file(o.heldout_of)},
          {"init", o.init == "noise" ? nlohmann::json("noise") : file(o.init)}, {"seed", o.seed},
          {"steps", o.search.steps}, {"max_poses", o.max_poses}, {"target", o.target},
          {"masks", o.masks.empty() ? nlohmann::json(nullptr) : nlohmann::json(fs::absolute(o.masks).string())},
          {"box", o.box}, {"detections", file(o.detections)}, {"min_score", o.detection.min_score},
          {"occluder_min_score", o.detection.occluder_min_score},
          {"edge_band", o.detection.edge_band}, {"accept_margin", o.accept_margin},
          {"score", o.score}, {"outside_weight", o.search.outside_weight},
          {"prior", {o.prior_degree.value_or(-1), o.prior_pixel.value_or(-1), o.prior_depth.value_or(-1)}},
          {"centring_weight", o.centring_weight ? nlohmann::json(*o.centring_weight) : nlohmann::json(nullptr)},
          {"keep", o.keep}, {"candidates", o.candidates}, {"lod", o.lod},
          {"frame", {o.search.frame.width, o.search.frame.height}}, {"batch_images", o.batch_images}};
}

// Each start's target from its matched detection: the detection's mask, and where the object may
// be hidden (the image's other detections and the mask's edge band). An image's detections are
// decoded once for all its starts.
std::vector<std::shared_ptr<const GivenTarget>> detection_targets(const BopDataset& dataset,
                                                                  std::span<const EpisodeStart> starts,
                                                                  const DetectionTargets& detections) {
  std::vector<std::shared_ptr<const GivenTarget>> out;
  std::vector<uint8_t> occluders;  // of `occluders_image`, the batch's images in turn
  const BopImage* occluders_image = nullptr;
  for (const EpisodeStart& st : starts) {
    const BopAnnotation& a = *st.annotation;
    const BopImage& image = dataset.image_of(a);
    if (&image != occluders_image)
      occluders = detections.occluders_of(a.scene_id, a.im_id, image.width, image.height), occluders_image = &image;
    DetectionTargets::Masks m = detections.masks_of(a, occluders, image.width, image.height);
    out.push_back(std::make_shared<const GivenTarget>(GivenTarget{
        .mask = std::move(m.target), .ignore = std::move(m.ignore), .width = image.width, .height = image.height,
        .name = fmt::format("{} (detection {} of {})", target_name(a), detections.detection_of(a)->index,
                            detections.source())}));
  }
  return out;
}

std::vector<SearchResult> refine_batch_by_search(vulkan::Context& ctx, const BopDataset& dataset,
                                                 const MeshTable& meshes, std::span<const EpisodeStart> starts,
                                                 const SearchConfig& cfg, TargetSource target, Progress& bar) {
  std::vector<std::shared_ptr<const Image8>> masks;
  std::vector<SearchEpisode> episodes;
  for (const EpisodeStart& st : starts) {
    const BopAnnotation& a = *st.annotation;
    const BopImage& image = dataset.image_of(a);
    SearchEpisode e{.target = {.mesh = meshes.entry.at(a.obj_id), .K = image.K, .name = target_name(a)},
                    .initial = st.initial};
    if (const auto& given = st.given) {
      e.target.name = given->name;
      e.target.mask = {given->mask, given->width, given->height};
      e.target.ignore = {given->ignore, given->width, given->height};
    } else if (target == TargetSource::kRender) {
      e.target.pose = a.pose;
    } else {
      const auto& path = target_mask_file(a, target);
      masks.push_back(std::make_shared<const Image8>(read_image(path, 1)));
      e.target.name = target_name(a, path);
      e.target.mask = {masks.back()->pixels, masks.back()->width, masks.back()->height};
    }
    episodes.push_back(e);
  }
  size_t advanced = 0;
  auto refined = refine_by_search(ctx, meshes.meshes, episodes, cfg, [&](int step, int, int) {
    if (step > 0) bar.advance(starts.size()), advanced += starts.size();
  });
  bar.advance(starts.size() * size_t(std::max(1, cfg.steps)) - advanced);  // the steps an early stop saved
  return refined;
}

std::vector<SearchResult> refine_batch_with_policy(const PolicyRefiner& policy, std::span<const EpisodeStart> starts,
                                                   const SearchConfig& cfg, Progress& bar) {
  const size_t per_pose = size_t(std::max(1, cfg.steps));
  size_t reported = 0;
  auto refined = policy.refine(starts, [&](int done, int) {
    bar.advance((size_t(done) - reported) * per_pose);
    reported = size_t(done);
  });
  bar.advance((starts.size() - reported) * per_pose);
  return refined;
}

// A policy's poses judged as the search refiner's are, for the never-worse rule: each start's and
// each refined pose's score against its detection (the visible coverage, less the start prior's
// cost of the refined pose), all in one search of no steps. Sets the results' scores and IoUs.
void score_as_search(vulkan::Context& ctx, const BopDataset& dataset, const MeshTable& meshes,
                     std::span<const EpisodeStart> starts, const SearchConfig& cfg,
                     std::vector<SearchResult>& refined) {
  std::vector<EpisodeStart> both(starts.begin(), starts.end());
  for (size_t i = 0; i < starts.size(); ++i) both.push_back(starts[i]), both.back().initial = refined[i].pose;
  SearchConfig judge = cfg;
  judge.steps = 0;
  Progress quiet("", 0, 0, false);
  const auto scores = refine_batch_by_search(ctx, dataset, meshes, both, judge, TargetSource::kRender, quiet);
  for (size_t i = 0; i < starts.size(); ++i) {
    const SearchResult& start = scores[i];
    const SearchResult& end = scores[starts.size() + i];
    SearchResult& r = refined[i];
    r.iou_initial = start.iou_initial, r.score_initial = start.score_initial;
    r.iou = end.iou_initial;
    r.score = end.score_initial - cfg.prior.cost(r.pose, starts[i].initial, dataset.image_of(*starts[i].annotation).K);
  }
}

// --detections: every row of --init, in file order, with its refined pose where it was refined
// (its start where the refinement did not beat it); the score stays the estimator's, so BOP's
// evaluation ranks a method's estimates as before, and the time adds the refinement's to the
// estimator's time for the image.
std::vector<BopResult> rows_at(const Instances& in, const std::vector<SearchResult>& refined, size_t step,
                               const std::map<std::pair<int, int>, double>& image_seconds) {
  std::vector<BopResult> out = in.rows;
  for (size_t k = 0; k < out.size(); ++k) {
    BopResult& r = out[k];
    if (const int start = in.start_of_row[k]; start >= 0) {
      const auto& traj = refined[size_t(start)].trajectory;
      r.pose = traj[std::min(step, traj.size() - 1)];
    }
    const auto seconds = image_seconds.find({r.scene_id, r.im_id});
    if (seconds != image_seconds.end()) r.time_s = std::max(0.0, r.time_s) + seconds->second;
    r.line = 0;
  }
  return out;
}

// The never-worse rule: a refined pose is returned only where the search's score (against its
// detection's mask, occluders left out) beats its start's by `margin`; elsewhere the start is,
// its whole trajectory standing still. Logs how many of each.
void keep_starts_not_beaten(std::span<const EpisodeStart> starts, std::vector<SearchResult>& refined,
                            double margin) {
  size_t kept = 0;
  for (size_t i = 0; i < refined.size(); ++i) {
    SearchResult& r = refined[i];
    if (r.score >= r.score_initial + margin) continue;
    ++kept;
    r.pose = starts[i].initial;
    r.iou = r.iou_initial;
    r.score = r.score_initial;
    r.steps = 0;
    std::fill(r.trajectory.begin(), r.trajectory.end(), starts[i].initial);
  }
  spdlog::info("{} of {} refined poses beat their start's score by the margin {:.3f} and are returned; {} keep "
               "their start", refined.size() - kept, refined.size(), margin, kept);
}

void run_refine(const RefineOptions& o) {
  const DistributedConfig distributed = distributed_config_from_environment();
  if (o.nproc > 1)
    return launch_local_ranks("refine", o.nproc, distributed, o.out.string(),
                              "; --resume redoes none of the batches they finished");
  quiet_unless_root(distributed);
  const bool root = distributed.rank == 0;
  if (o.method == "search" && o.keep != "last")
    throw std::invalid_argument("refine: --keep applies to --method policy (the search refiner's poses only ever "
                                "improve the IoU, so its last is its best)");
  if (o.method == "policy" && o.checkpoint.empty())
    throw std::invalid_argument("refine: --method policy needs --checkpoint RUN/checkpoint.pt (from posefree train)");
  Instances in = open_instances(o);
  const BopDataset& dataset = in.dataset;
  std::vector<EpisodeStart>& starts = in.starts;
  const TargetSource target = in.target;
  SearchConfig cfg = o.search;
  cfg.joint = o.candidates == "joint";
  // A visible part's centroid is not the object's: with a segmentation's masks the centring term
  // would pull an occluded object towards what is seen of it.
  cfg.reward.sigma_c = o.centring_weight.value_or(in.detections ? 0.0 : cfg.reward.sigma_c);
  const std::string score = o.score != "auto" ? o.score : in.detections ? "visible" : "reward";
  cfg.score = score == "visible" ? SearchScore::kVisibleCoverage : SearchScore::kReward;
  const StartPrior prior = in.detections ? kDetectionPrior : StartPrior{};
  cfg.prior = {.per_degree = o.prior_degree.value_or(prior.per_degree),
               .per_pixel = o.prior_pixel.value_or(prior.per_pixel),
               .per_depth_percent = o.prior_depth.value_or(prior.per_depth_percent)};

  if (starts.empty() && in.detections) {  // nothing to refine: every row as it is
    if (!root) return;
    write_bop_results(o.out, rows_at(in, {}, 0, {}));
    spdlog::warn("no estimate of {} has a detection to refine against: wrote its {} rows unchanged to {}", o.init,
                 in.rows.size(), o.out.string());
    return;
  }
  std::vector<int> objects;
  for (const EpisodeStart& st : starts) objects.push_back(st.annotation->obj_id);

  vulkan::Context ctx({.device = device_of_rank(o.device, distributed)});
  // What every batch uses, loaded once: the search refiner's mesh table (also the judge of a
  // policy's poses with --detections) and the policy with its meshes.
  MeshTable search_meshes;  // the search refiner's, one table for every batch
  std::optional<PolicyRefiner> policy;
  if (o.method == "search" || in.detections) {
    search_meshes =
        mesh_table(load_object_meshes(ctx, dataset, objects, o.lod, std::max(cfg.frame.width, cfg.frame.height)));
  }
  if (o.method == "policy") {
    policy.emplace(ctx, dataset, objects, o.checkpoint,
                   PolicyRefineConfig{.steps = cfg.steps, .target = target, .box = parse_box_source(o.box),
                                      .lod = o.lod,
                                      .keep = o.keep == "best-iou" ? PolicyKeep::kBestIou : PolicyKeep::kLast});
  }
  // Each rank refines its share of the images, batch by batch, into the parts folder; rank 0 then
  // writes the results of all of them. The ranks wait at most a day for the slowest.
  RankGroup ranks(distributed, std::chrono::hours(24));
  const std::vector<RefineBatch> batches = refine_batches(starts, o.batch_images, ranks.world_size());
  std::optional<RefineParts> parts;
  if (root) parts.emplace(o.out, run_description(o), o.resume);  // set up (or checked) by rank 0 alone
  ranks.barrier("refine: waiting for rank 0 to set up " + o.out.string() + ".parts");
  if (!root) parts.emplace(o.out, run_description(o), /*resume=*/true);
  const size_t per_pose = size_t(std::max(1, cfg.steps));
  size_t own_poses = 0, own_batches = 0, resumed = 0;
  for (const RefineBatch& b : batches)
    if (b.rank == ranks.rank()) own_poses += b.starts.size(), ++own_batches;
  Progress bar(fmt::format("{} ({} poses, {} batch{}{})", o.method, own_poses, own_batches, own_batches == 1 ? "" : "es",
                           ranks.world_size() > 1 ? fmt::format(" of rank 0 of {}", ranks.world_size()) : ""),
               own_poses * per_pose, 0, root);
  std::vector<std::optional<RefinedBatch>> done(batches.size());  // this rank's, then rank 0's all
  for (size_t k = 0; k < batches.size(); ++k) {
    const RefineBatch& b = batches[k];
    if (b.rank != ranks.rank()) continue;
    if ((done[k] = parts->load(k, b.starts))) {
      ++resumed;
      bar.advance(b.starts.size() * per_pose);
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    done[k].emplace();
    std::vector<EpisodeStart> batch(b.starts.begin(), b.starts.end());
    if (in.detections) {
      const auto given = detection_targets(dataset, batch, *in.detections);
      for (size_t i = 0; i < batch.size(); ++i) batch[i].given = given[i];
    }
    if (policy) {
      done[k]->results = refine_batch_with_policy(*policy, batch, cfg, bar);
      if (in.detections) score_as_search(ctx, dataset, search_meshes, batch, cfg, done[k]->results);
    } else {
      done[k]->results = refine_batch_by_search(ctx, dataset, search_meshes, batch, cfg, target, bar);
    }
    done[k]->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    parts->save(k, b.starts, *done[k]);
  }
  bar.finish();
  if (resumed > 0) spdlog::info("resumed: {} of {} batches were finished before", resumed, own_batches);
  ranks.barrier("refine: rank " + std::to_string(ranks.rank()) + " waiting for the other ranks' batches");
  if (!root) return;
  std::vector<SearchResult> refined;
  std::vector<double> seconds_of;  // each pose's share of its batch's time
  for (size_t k = 0; k < batches.size(); ++k) {
    if (!done[k]) done[k] = parts->load(k, batches[k].starts);  // another rank's
    if (!done[k])
      throw std::runtime_error(fmt::format("refine: batch {} of rank {} is not in {}: run again with --resume",
                                           k, batches[k].rank, parts->folder().string()));
    for (SearchResult& r : done[k]->results) refined.push_back(std::move(r));
    seconds_of.insert(seconds_of.end(), batches[k].starts.size(), done[k]->seconds / double(batches[k].starts.size()));
  }
  // Each pose's scores as the search left them, before the never-worse rule, for --summary.
  nlohmann::json poses = nlohmann::json::array();
  for (size_t i = 0; i < starts.size(); ++i) {
    const BopAnnotation& a = *starts[i].annotation;
    poses.push_back({{"scene_id", a.scene_id}, {"im_id", a.im_id}, {"obj_id", a.obj_id}, {"score_initial", refined[i].score_initial},
                     {"score", refined[i].score}, {"iou_initial", refined[i].iou_initial}, {"iou", refined[i].iou},
                     {"steps", refined[i].steps}});
  }
  for (size_t k = 0; k < in.start_of_row.size(); ++k)  // --detections: which row of --init each pose is
    if (in.start_of_row[k] >= 0) poses[size_t(in.start_of_row[k])]["row"] = in.rows[k].line;
  if (in.detections) keep_starts_not_beaten(starts, refined, o.accept_margin);
  for (size_t i = 0; i < starts.size(); ++i) poses[i]["returned"] = refined[i].steps > 0 ? "refined" : "start";

  nlohmann::json json = print_refine_summary(dataset, starts, refined, seconds_of, o.method, cfg.steps);
  json["poses"] = std::move(poses);
  if (!o.summary.empty()) write_file_atomically(o.summary, json.dump(2) + '\n');
  // BOP's time is per image, the same for all its estimates.
  std::map<std::pair<int, int>, double> image_seconds;
  for (size_t i = 0; i < starts.size(); ++i)
    image_seconds[{starts[i].annotation->scene_id, starts[i].annotation->im_id}] += seconds_of[i];
  const size_t last = size_t(cfg.steps);
  const auto results_after = [&](size_t step) {
    return in.detections ? rows_at(in, refined, step, image_seconds) : results_at(starts, refined, step, image_seconds);
  };
  write_bop_results(o.out, results_after(last));
  if (!o.trajectory_dir.empty()) {
    std::filesystem::create_directories(o.trajectory_dir);
    for (size_t step = 0; step <= last; ++step)
      write_bop_results(o.trajectory_dir / fmt::format("step_{:03d}.csv", step), results_after(step));
  }

  parts->remove();
  spdlog::info("wrote {} estimates to {}{}", starts.size(), o.out.string(),
               o.trajectory_dir.empty() ? "" : " and one results file per step to " + o.trajectory_dir.string());
}

}  // namespace

void add_refine_command(CLI::App& app) {
  auto o = std::make_shared<RefineOptions>();
  auto* cmd = app.add_subcommand(
      "refine",
      "Refine initial poses of a BOP dataset's objects and write BOP results (CSV). Per object: the IoU "
      "with the target masks and, where the dataset has ground truth, Proj.2D@5px. Data without ground "
      "truth (no scene_gt.json: your own frames) needs --init FILE.csv and masks (the scenes' mask_visib/ "
      "or --masks DIR), matched to the estimates by box.");
  cmd->add_option("--method", o->method,
                  "search: greedy batched search over the discrete actions; policy: a trained policy "
                  "(--checkpoint), greedy")->capture_default_str()->check(CLI::IsMember({"search", "policy"}));
  cmd->add_option("--checkpoint", o->checkpoint,
                  "RUN/checkpoint.pt of posefree train, or a shipped policy by name (ape_box, ape_mask, lmo_box, lmo_visible: "
                  "assets/policies/) (--method policy)")
      ->transform(shipped_file({"policies"}, ".pt"));
  cmd->add_option("--dataset", o->dataset, "BOP dataset folder (models/, SPLIT/)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o->split, "Split folder under the dataset")->capture_default_str();
  cmd->add_option("--heldout-of", o->heldout_of,
                  "A checkpoint of posefree train: refine only the instances its run held out (its split, "
                  "min visib and objects; --split and --min-visib are then the run's); a shipped policy by name")
      ->transform(shipped_file({"policies"}, ".pt"));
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
  cmd->add_option("--summary", o->summary,
                  "Also write the printed table as JSON (per object and all: IoU, Proj.2D@5px, steps, "
                  "ms and renders per pose per step) and each refined pose's scores (\"poses\": the search's "
                  "score and IoU at the start and at its end, and whether the refined pose or the start is returned)");
  cmd->add_option("--target", o->target,
                  "Target masks: render (from the ground-truth poses), mask_visib or mask (the dataset's files); "
                  "auto: render where there is ground truth and no --masks, else mask_visib")
      ->capture_default_str()->check(CLI::IsMember({"auto", "render", "mask_visib", "mask"}));
  cmd->add_option("--masks", o->masks,
                  "Your own instance masks (the visible part, e.g. a segmentation's): DIR/SCENE/IMAGE_K.png, "
                  "SCENE and IMAGE 6-digit ids, K any number; each is matched to the initial pose whose box "
                  "overlaps it most")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--detections", o->detections,
                  "A segmentation's detections (BOP/COCO JSON: scene_id, image_id, category_id, score, bbox, "
                  "segmentation as COCO RLE, either form): each estimate of --init is refined against the mask of "
                  "the detection of its class that its box overlaps most; all other detections of its image (any "
                  "class) may hide it. Reads no ground truth. An estimate without a detection's mask (a box "
                  "alone is not refined against), and one whose refined pose does not beat its start by "
                  "--accept-margin, is written as given. With --method policy the policy steps against the "
                  "mask (its box channel: the mask's box) and its pose is judged by the search's score")
      ->check(CLI::ExistingFile);
  cmd->add_option("--min-score", o->detection.min_score, "--detections: the lowest score of a target detection")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--occluder-min-score", o->detection.occluder_min_score,
                  "--detections: the lowest score of a detection that may hide another object")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--edge-band", o->detection.edge_band,
                  "--detections: rendered pixels in a band outside a detection mask's outline, as a fraction of "
                  "the mask's box (at least 1 px; 0: none), count neither in nor out (a segmentation's outline is "
                  "a pixel or two off, mostly inside the object's)")
      ->capture_default_str()->check(CLI::Range(0.0, 0.5));
  cmd->add_option("--accept-margin", o->accept_margin,
                  "--detections: the never-worse rule: a refined pose (the search's or the policy's) is returned "
                  "only if the search's score against its detection's mask, less the start prior's cost, beats "
                  "its start's by at least this; else the start")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--centring-weight", o->centring_weight,
                  "--method search: weight of the centring term in the score of a step (the reward's sigma_C; "
                  "default 1, and 0 with --detections, whose visible parts' centroids are not the objects')")
      ->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--score", o->score,
                  "--method search: what the search maximises: reward (the environment's, IoU-based: for whole "
                  "silhouettes), visible (for visible-part masks: the target's covered fraction less "
                  "--outside-weight x the rendered pixels outside it and its occluders, per target pixel); auto: "
                  "visible with --detections, else reward")
      ->capture_default_str()->check(CLI::IsMember({"auto", "reward", "visible"}));
  cmd->add_option("--outside-weight", o->search.outside_weight,
                  "--score visible: the cost of a rendered pixel outside the target and its occluders, against 1 "
                  "for a target pixel left uncovered")
      ->capture_default_str()->check(CLI::Range(0.0, 100.0));
  cmd->add_option("--prior-degree", o->prior_degree,
                  fmt::format("The score a pose loses per degree of rotation from its start (a prior that keeps poses "
                              "near their starts unless the mask says otherwise: the search maximises the score less "
                              "it, and with --detections the never-worse rule judges any method's poses by that; "
                              "default 0, and {} with --detections)", kDetectionPrior.per_degree))
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--prior-pixel", o->prior_pixel,
                  fmt::format("The score lost per pixel the object's origin moves in the image "
                              "(default 0, and {} with --detections)", kDetectionPrior.per_pixel))
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--prior-depth", o->prior_depth,
                  fmt::format("The score lost per percent of depth change (default 0, and {} with "
                              "--detections)", kDetectionPrior.per_depth_percent))
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--keep", o->keep,
                  "--method policy: the pose returned: last (the policy's last step) or best-iou (the step whose "
                  "render best overlaps the target mask; for users who have the mask, at no extra cost)")
      ->capture_default_str()->check(CLI::IsMember({"last", "best-iou"}));
  cmd->add_option("--box", o->box,
                  "--method policy: the state's box channel: target (the target mask's box, i.e. a 2D "
                  "detection's; with --detections the detection mask's), initial (the initial pose's box, the "
                  "paper's test time) or visible (the annotations' bbox_visib)")
      ->capture_default_str()->check(CLI::IsMember({"target", "initial", "visible"}));
  cmd->add_option("--candidates", o->candidates,
                  "joint: all 169 (rotation, translation) pairs per step; single: the 24 single ops")
      ->capture_default_str()->check(CLI::IsMember({"joint", "single"}));
  cmd->add_option("--frame-width", o->search.frame.width, "Reward-frame raster width")->capture_default_str();
  cmd->add_option("--frame-height", o->search.frame.height, "Reward-frame raster height")->capture_default_str();
  cmd->add_option("--lod", o->lod, "Mesh for the masks: none, auto or a triangle count")->capture_default_str();
  cmd->add_option("--device", o->device, "Vulkan device index or name (default: POSEFREE_DEVICE, else best)");
  cmd->add_option("--batch-images", o->batch_images,
                  "Images refined together in one batch (0: all); each finished batch is kept in OUT.parts/ "
                  "until the results are written")->capture_default_str();
  cmd->add_flag("--resume", o->resume,
                "Continue an interrupted run with the same options: the batches it finished are not "
                "refined again");
  cmd->add_option("--nproc", o->nproc,
                  "Data-parallel ranks to start on this machine, each refining its share of the images "
                  "(docs/distributed.md); rank 0 writes the one results file. Under torchrun or srun, leave it "
                  "out: RANK, WORLD_SIZE, MASTER_ADDR and MASTER_PORT are read")
      ->check(CLI::PositiveNumber);
  cmd->callback([o] { run_refine(*o); });
}

}  // namespace posefree::cli
