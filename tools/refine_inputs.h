// What `posefree refine` refines, from its options: the dataset (with its ground truth, or opened
// from the estimates of --init where it has none), the starts, and the targets: rendered from the
// ground truth, the split's or the user's mask files, or a segmentation's detections.
#pragma once

#include <optional>
#include <vector>

#include "envs/batch_env.h"
#include "envs/bop_dataset.h"
#include "envs/bop_results.h"
#include "envs/detection_targets.h"
#include "envs/episode_source.h"
#include "tools/refine_options.h"

namespace posefree::cli {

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

// The instances of a run; throws std::invalid_argument for options that do not fit the data
// (noise starts without ground truth, --detections with --masks, ...), naming what to do.
Instances open_instances(const RefineOptions& o);

}  // namespace posefree::cli
