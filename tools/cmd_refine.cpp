// posefree refine: refines initial poses of a BOP dataset's objects and writes BOP results.
//   --method search: the batched search refiner (envs/search_refiner.h); --method policy: a
//   trained policy (train/policy_refiner.h). Both need target masks: rendered from the ground
//   truth (--target render) or mask files. On data without ground truth (no scene_gt.json: a
//   user's own frames) the instances are the estimates of --init and their masks are matched to
//   them by box (envs/instance_masks.h): the split's own mask files or --masks DIR. With
//   --detections (a segmentation's BOP/COCO detections) the estimates of --init are refined
//   against their matched detections' masks, the other detections counting as regions that may
//   hide them (envs/detection_targets.h), no ground truth read even where there is one; a pose is
//   returned refined only where its score beats its start's by --accept-margin.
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
#include "envs/instance_masks.h"
#include "envs/object_meshes.h"
#include "envs/pose_metrics.h"
#include "envs/search_refiner.h"
#include "train/data_split.h"
#include "train/policy_refiner.h"
#include "tools/commands.h"
#include "tools/progress.h"
#include "tools/refine_parts.h"

namespace posefree::cli {
namespace {

// The start prior with --detections, chosen on the first 70 % of the LM-O sample's frames with
// real estimates and detections (docs/refining_your_data.md): weaker priors let the search follow
// the masks' errors, and the poses get worse on average.
constexpr StartPrior kDetectionPrior{.per_degree = 0.005, .per_pixel = 0.005, .per_depth_percent = 0.01};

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
  std::filesystem::path summary;         // the printed table as JSON, when set
  std::filesystem::path heldout_of;      // a checkpoint: refine only the frames its run held out
  std::string target = "auto";  // render with ground truth (and no --masks), else mask_visib
  std::filesystem::path masks;   // instance masks DIR/SCENE/IMAGE_K.png, matched by box
  std::filesystem::path detections;  // BOP/COCO detections JSON: targets and occluders
  DetectionTargetConfig detection;
  double accept_margin = 0.05;  // --detections: the score gain a refined pose needs over its start
  // The search's start prior; default none, and kDetectionPrior with --detections.
  std::optional<double> prior_degree, prior_pixel, prior_depth;
  std::optional<double> centring_weight;  // the search's sigma_C; default 1, 0 with --detections
  std::string score = "auto";  // the search's score: reward, visible (coverage); auto: visible with --detections
  std::string box = "target";  // --method policy: the state's box channel
  std::string keep = "last";    // --method policy: last or best-iou pose of the trajectory
  std::string candidates = "joint";
  std::string lod = "auto";
  std::string device;
  SearchConfig search;
  size_t batch_images = 64;  // images refined together; 0: all in one batch
  bool resume = false;
};

// Per-object accumulators of the printed summary.
struct Summary {
  int n = 0;
  int with_gt = 0;  // poses with ground truth: Proj.2D's denominator
  double iou0 = 0, iou = 0, proj0 = 0, proj = 0, steps = 0, seconds = 0, renders = 0;
};

// Means per pose; the cost per pose and per step asked for (the test-time budget of a method).
// Proj.2D is null without ground truth.
nlohmann::json to_json(const Summary& s, int steps) {
  const double per_step = double(std::max(1, steps)) * s.n;
  const auto percent = [&](double count) -> nlohmann::json {
    if (s.with_gt == 0) return nullptr;
    return 100 * count / s.with_gt;
  };
  return {{"poses", s.n}, {"iou_initial", s.iou0 / s.n}, {"iou", s.iou / s.n},
          {"proj2d_5px_initial", percent(s.proj0)}, {"proj2d_5px", percent(s.proj)},
          {"mean_steps", s.steps / s.n}, {"ms_per_pose_per_step", 1000 * s.seconds / per_step},
          {"renders_per_pose_per_step", s.renders / per_step}};
}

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

// `starts` in consecutive batches of at most `images` whole images each (0: one batch).
std::vector<std::span<const EpisodeStart>> image_batches(std::span<const EpisodeStart> starts, size_t images) {
  std::vector<std::span<const EpisodeStart>> out;
  size_t begin = 0, count = 0;
  for (size_t i = 0; i < starts.size(); ++i) {
    const BopAnnotation& a = *starts[i].annotation;
    const bool new_image = i == 0 || a.scene_id != starts[i - 1].annotation->scene_id ||
                           a.im_id != starts[i - 1].annotation->im_id;
    if (new_image && images > 0 && count == images) {
      out.push_back(starts.subspan(begin, i - begin));
      begin = i, count = 0;
    }
    count += new_image;
  }
  if (begin < starts.size()) out.push_back(starts.subspan(begin));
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

std::vector<SearchResult> refine_batch_by_search(vulkan::Context& ctx, const BopDataset& dataset,
                                                 const MeshTable& meshes, std::span<const EpisodeStart> starts,
                                                 const SearchConfig& cfg, TargetSource target,
                                                 const DetectionTargets* detections, Progress& bar) {
  std::vector<std::shared_ptr<const Image8>> masks;
  std::vector<DetectionTargets::Masks> detection_masks;
  detection_masks.reserve(starts.size());  // the episodes' views point into it
  std::vector<uint8_t> occluders;          // of `occluders_image`, the batch's images in turn
  const BopImage* occluders_image = nullptr;
  std::vector<SearchEpisode> episodes;
  for (const EpisodeStart& st : starts) {
    const BopAnnotation& a = *st.annotation;
    const BopImage& image = dataset.image_of(a);
    SearchEpisode e{.target = {.mesh = meshes.entry.at(a.obj_id), .K = image.K, .name = target_name(a)},
                    .initial = st.initial};
    if (detections) {
      if (&image != occluders_image)
        occluders = detections->occluders_of(a.scene_id, a.im_id, image.width, image.height), occluders_image = &image;
      const DetectionTargets::Masks& m =
          detection_masks.emplace_back(detections->masks_of(a, occluders, image.width, image.height));
      e.target.name = fmt::format("{} (detection {} of {})", target_name(a), detections->detection_of(a)->index,
                                  detections->source());
      e.target.mask = {m.target, image.width, image.height};
      e.target.ignore = {m.ignore, image.width, image.height};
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

// What a run refines: the dataset (with its ground truth, or opened from the estimates of
// --init where it has none), one start per pose to refine, and the target source.
struct Instances {
  BopDataset dataset;  // the starts point into it (its annotations stay in place when moved)
  std::vector<EpisodeStart> starts;
  TargetSource target = TargetSource::kRender;
  // --detections: the targets, every row of --init in file order, and the start each row is
  // refined as (its index in `starts`; -1: written as it is).
  std::optional<DetectionTargets> detections;
  std::vector<BopResult> rows;
  std::vector<int> start_of_row;
};

// --detections: the estimates of --init, each matched to a detection of its class, and nothing
// read of a ground truth (the split is opened as data without it, whatever it holds).
Instances open_detection_instances(const RefineOptions& o) {
  if (o.init == "noise")
    throw std::invalid_argument("refine: --detections refines the estimates of --init FILE.csv (a pose estimator's "
                                "BOP results); give them");
  if (o.min_visib > 0 || !o.heldout_of.empty() || !o.masks.empty() || o.target != "auto")
    throw std::invalid_argument("refine: --detections gives the targets (its masks) and reads no ground truth: "
                                "--min-visib, --heldout-of, --masks and --target do not apply");
  Instances in;
  in.rows = read_bop_results(o.init);
  std::vector<BopResult> estimates = in.rows;
  if (const size_t missed = std::erase_if(estimates, is_missed_detection))
    spdlog::info("{}: {} rows are missed detections (identity rotation, t = 0): written as they are", o.init,
                 missed);
  in.dataset = BopDataset::open_estimates({.root = o.dataset, .split = o.split, .objects = o.objects}, estimates);
  in.target = TargetSource::kMaskVisib;
  in.detections.emplace(in.dataset, read_detections(o.detections), o.detection, o.detections.string());
  // Row k of an image that open_estimates kept is that image's annotation with gt_index k.
  std::map<std::pair<int, int>, int> kept_of_image;
  std::map<NoTarget, size_t> unmatched;
  for (const BopResult& r : in.rows) {
    int start = -1;
    const BopImage* image = in.dataset.find_image(r.scene_id, r.im_id);
    if (!is_missed_detection(r) && image && in.dataset.objects().contains(r.obj_id)) {
      const BopAnnotation& a = image->annotations.at(size_t(kept_of_image[{r.scene_id, r.im_id}]++));
      const NoTarget why = in.detections->reason(a);
      if (why == NoTarget::kNone) {
        start = int(in.starts.size());
        in.starts.push_back({&a, a.pose});
      } else {
        ++unmatched[why];
      }
    }
    in.start_of_row.push_back(start);
  }
  for (const auto& [why, count] : unmatched)
    spdlog::info("{} estimates keep their start pose: {}", count, to_string(why));
  if (o.max_poses > 0 && in.starts.size() > o.max_poses) {
    in.starts.resize(o.max_poses);
    for (int& k : in.start_of_row) k = k >= int(o.max_poses) ? -1 : k;
  }
  spdlog::info("refining {} of the {} rows of {} against the masks of {}", in.starts.size(), in.rows.size(),
               o.init, o.detections.string());
  return in;
}

Instances open_instances(const RefineOptions& o) {
  if (!o.detections.empty()) return open_detection_instances(o);
  // --heldout-of: the frames a training run held out, opened as the run opened its dataset (its
  // split, which has ground truth: training needs it).
  std::optional<TrainConfig> run;
  if (!o.heldout_of.empty()) {
    run = checkpoint_training_config(o.heldout_of);
    if (!o.objects.empty()) run->run.objects = o.objects;
  }
  // Data without ground truth (no scene_gt.json: a user's own frames) refines the estimates of
  // --init against mask files; nothing on that path reads a ground truth.
  const bool ground_truth = run || split_has_ground_truth(o.dataset, o.split);
  const std::string where = fmt::format("{} split '{}'", o.dataset.string(), o.split);
  if (!ground_truth) {
    if (o.init == "noise")
      throw std::invalid_argument(fmt::format(
          "refine: {} has no scene_gt.json, so there is no ground truth to add noise to: give the "
          "initial poses with --init FILE.csv (a detector's or another method's estimates, BOP results)", where));
    if (o.min_visib > 0)
      throw std::invalid_argument(fmt::format("refine: --min-visib needs the visible fractions of ground truth "
                                              "(scene_gt_info.json); {} has none", where));
  }
  const std::string target_name =
      o.target != "auto" ? o.target : ground_truth && o.masks.empty() ? "render" : "mask_visib";
  const TargetSource target = parse_target_source(target_name);
  if (target == TargetSource::kRender && !ground_truth)
    throw std::invalid_argument(fmt::format(
        "refine: {} has no ground truth to render target masks from: use the scenes' mask files (--target "
        "mask_visib or mask) or your own (--masks DIR)", where));
  if (!o.masks.empty() && target != TargetSource::kMaskVisib)
    throw std::invalid_argument("refine: --masks gives the visible part of each instance, i.e. --target mask_visib, "
                                "not " + target_name);

  std::vector<BopResult> estimates = o.init == "noise" ? std::vector<BopResult>{} : read_bop_results(o.init);
  if (const size_t missed = std::erase_if(estimates, is_missed_detection))
    spdlog::info("{}: {} rows are missed detections (identity rotation, t = 0), not estimates: they are not refined",
                 o.init, missed);
  const BopDatasetOptions options{.root = o.dataset, .split = o.split, .objects = o.objects,
                                  .min_visib_fract = o.min_visib};
  Instances in{.dataset = run            ? open_training_dataset(o.dataset, *run)
                          : ground_truth ? BopDataset::open(options)
                                         : BopDataset::open_estimates(options, estimates),
               .target = target};
  BopDataset& dataset = in.dataset;
  // Mask files that no ground truth indexes, matched to the instances by box.
  const bool visible = target == TargetSource::kMaskVisib;
  if (!o.masks.empty()) {
    match_mask_files(dataset, [&](int scene) { return o.masks / fmt::format("{:06d}", scene); }, true);
  } else if (!ground_truth) {
    match_mask_files(dataset, [&](int scene) {
      return o.dataset / o.split / fmt::format("{:06d}", scene) / (visible ? "mask_visib" : "mask");
    }, visible);
  }
  const auto annotations = run ? training_split(dataset, *run).test : dataset.annotations();
  if (annotations.empty())
    throw std::invalid_argument(
        run ? fmt::format("refine: the run of {} held out no annotation of {}", o.heldout_of.string(), o.dataset.string())
            : fmt::format("refine: no annotations in {} after the filters (objects, --min-visib {})", where,
                          o.min_visib));
  std::vector<EpisodeStart>& starts = in.starts;
  starts = !ground_truth        ? starts_at_estimates(annotations)
           : o.init == "noise" ? noisy_starts(annotations, InitNoiseConfig{}, o.seed)
                               : starts_from_results(annotations, estimates);
  if (starts.empty())
    throw std::invalid_argument("refine: " + o.init + " holds no estimate for the dataset's objects");
  if (o.max_poses > 0 && starts.size() > o.max_poses) starts.resize(o.max_poses);
  if (!ground_truth)
    spdlog::info("{} has no ground truth: refining the {} estimates of {} against {} masks; no accuracy is printed",
                 where, starts.size(), o.init, o.masks.empty() ? target_name + " file" : o.masks.string());
  return in;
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
  if (o.method == "search" && o.keep != "last")
    throw std::invalid_argument("refine: --keep applies to --method policy (the search refiner's poses only ever "
                                "improve the IoU, so its last is its best)");
  if (o.method == "policy" && !o.detections.empty())
    throw std::invalid_argument("refine: --detections is refined by --method search (the shipped policies were "
                                "trained on whole silhouettes and take no occluder regions)");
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
    write_bop_results(o.out, rows_at(in, {}, 0, {}));
    spdlog::warn("no estimate of {} has a detection to refine against: wrote its {} rows unchanged to {}", o.init,
                 in.rows.size(), o.out.string());
    return;
  }
  std::vector<int> objects;
  for (const EpisodeStart& st : starts) objects.push_back(st.annotation->obj_id);

  vulkan::Context ctx({.device = o.device});
  // What every batch uses, loaded once: the search refiner's mesh table, or the policy and its meshes.
  MeshTable search_meshes;  // the search refiner's, one table for every batch
  std::optional<PolicyRefiner> policy;
  if (o.method == "search") {
    search_meshes =
        mesh_table(load_object_meshes(ctx, dataset, objects, o.lod, std::max(cfg.frame.width, cfg.frame.height)));
  } else {
    policy.emplace(ctx, dataset, objects, o.checkpoint,
                   PolicyRefineConfig{.steps = cfg.steps, .target = target, .box = parse_box_source(o.box),
                                      .lod = o.lod,
                                      .keep = o.keep == "best-iou" ? PolicyKeep::kBestIou : PolicyKeep::kLast});
  }
  const auto batches = image_batches(starts, o.batch_images);
  const RefineParts parts(o.out, run_description(o), o.resume);
  const size_t per_pose = size_t(std::max(1, cfg.steps));
  Progress bar(fmt::format("{} ({} poses, {} batch{})", o.method, starts.size(), batches.size(),
                           batches.size() == 1 ? "" : "es"),
               starts.size() * per_pose);
  std::vector<SearchResult> refined;
  std::vector<double> seconds_of;  // each pose's share of its batch's time
  size_t resumed = 0;
  for (size_t k = 0; k < batches.size(); ++k) {
    const std::span<const EpisodeStart> batch = batches[k];
    std::optional<RefinedBatch> done = parts.load(k, batch);
    if (done) {
      ++resumed;
      bar.advance(batch.size() * per_pose);
    } else {
      const auto t0 = std::chrono::steady_clock::now();
      done.emplace();
      done->results = policy ? refine_batch_with_policy(*policy, batch, cfg, bar)
                             : refine_batch_by_search(ctx, dataset, search_meshes, batch, cfg, target,
                                                      in.detections ? &*in.detections : nullptr, bar);
      done->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      parts.save(k, batch, *done);
    }
    for (SearchResult& r : done->results) refined.push_back(std::move(r));
    seconds_of.insert(seconds_of.end(), batch.size(), done->seconds / double(batch.size()));
  }
  bar.finish();
  if (resumed > 0) spdlog::info("resumed: {} of {} batches were finished before", resumed, batches.size());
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

  std::map<int, Summary> summary;
  std::map<int, ModelPoints> models;
  for (size_t i = 0; i < starts.size(); ++i) {
    const BopAnnotation& a = *starts[i].annotation;
    Summary& s = summary[a.obj_id];
    ++s.n;
    s.seconds += seconds_of[i];
    s.iou0 += refined[i].iou_initial;
    s.iou += refined[i].iou;
    if (a.has_ground_truth) {
      if (!models.count(a.obj_id)) models.emplace(a.obj_id, ModelPoints::of(dataset.objects().at(a.obj_id)));
      const auto points = models.at(a.obj_id).points();
      const Intrinsics& K = dataset.image_of(a).K;
      ++s.with_gt;
      s.proj0 += proj2d_error(points, starts[i].initial, a.pose, K) < 5.0;
      s.proj += proj2d_error(points, refined[i].pose, a.pose, K) < 5.0;
    }
    s.steps += refined[i].steps;
    s.renders += double(refined[i].renders);
  }

  fmt::print("\n{:>6} {:>6} {:>17} {:>22} {:>10} {:>13} {:>14}\n", "object", "poses", "mean IoU",
             "Proj.2D@5px (%)", "mean steps", "ms/pose/step", "renders/pose/step");
  Summary all;
  const auto row = [&](const std::string& name, const Summary& s) {
    const double per_step = double(std::max(1, cfg.steps)) * s.n;
    // Without ground truth there is no Proj.2D: a dash.
    const auto percent = [&](double count) {
      return s.with_gt > 0 ? fmt::format("{:.1f}", 100 * count / s.with_gt) : std::string("-");
    };
    fmt::print("{:>6} {:>6} {:>7.3f} -> {:>6.3f} {:>9} -> {:>9} {:>10.1f} {:>13.2f} {:>14.1f}\n", name, s.n,
               s.iou0 / s.n, s.iou / s.n, percent(s.proj0), percent(s.proj), s.steps / s.n,
               1000 * s.seconds / per_step, s.renders / per_step);
  };
  nlohmann::json json{{"method", o.method}, {"steps", cfg.steps}, {"objects", nlohmann::json::object()}};
  for (const auto& [obj_id, s] : summary) {
    row(std::to_string(obj_id), s);
    json["objects"][std::to_string(obj_id)] = to_json(s, cfg.steps);
    all.n += s.n, all.with_gt += s.with_gt, all.iou0 += s.iou0, all.iou += s.iou, all.proj0 += s.proj0, all.proj += s.proj,
        all.steps += s.steps, all.seconds += s.seconds, all.renders += s.renders;
  }
  row("all", all);
  json["all"] = to_json(all, cfg.steps);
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

  parts.remove();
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
  cmd->add_option("--checkpoint", o->checkpoint, "RUN/checkpoint.pt of posefree train (--method policy)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--dataset", o->dataset, "BOP dataset folder (models/, SPLIT/)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o->split, "Split folder under the dataset")->capture_default_str();
  cmd->add_option("--heldout-of", o->heldout_of,
                  "A checkpoint of posefree train: refine only the instances its run held out (its split, "
                  "min visib and objects; --split and --min-visib are then the run's)")
      ->check(CLI::ExistingFile);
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
                  "--accept-margin, is written as given")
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
                  "--detections: the never-worse rule: a refined pose is returned only if the search's score "
                  "against its detection's mask beats its start's by at least this; else the start")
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
                  fmt::format("--method search: the score a pose loses per degree of rotation from its start (a prior "
                              "that keeps poses near their starts unless the mask says otherwise; default 0, and {} "
                              "with --detections)", kDetectionPrior.per_degree))
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--prior-pixel", o->prior_pixel,
                  fmt::format("--method search: the score lost per pixel the object's origin moves in the image "
                              "(default 0, and {} with --detections)", kDetectionPrior.per_pixel))
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--prior-depth", o->prior_depth,
                  fmt::format("--method search: the score lost per percent of depth change (default 0, and {} with "
                              "--detections)", kDetectionPrior.per_depth_percent))
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--keep", o->keep,
                  "--method policy: the pose returned: last (the policy's last step) or best-iou (the step whose "
                  "render best overlaps the target mask; for users who have the mask, at no extra cost)")
      ->capture_default_str()->check(CLI::IsMember({"last", "best-iou"}));
  cmd->add_option("--box", o->box,
                  "--method policy: the state's box channel: target (the target mask's box, i.e. a 2D "
                  "detection; as in training) or initial (the initial pose's box, the paper's test time)")
      ->capture_default_str()->check(CLI::IsMember({"target", "initial"}));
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
  cmd->callback([o] { run_refine(*o); });
}

}  // namespace posefree::cli
