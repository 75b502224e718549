#include "tools/refine_inputs.h"

#include <map>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "envs/instance_masks.h"
#include "train/data_split.h"
#include "train/policy_refiner.h"

namespace posefree::cli {
namespace {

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

}  // namespace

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

}  // namespace posefree::cli
