// Which annotations a training run learns from and which it holds out: its objects (run.objects,
// all with a mesh when empty) of the dataset opened with run.split and run.min_visib, split by
// image (envs/annotation_split.h, by the rule of split_rule).
// The trainer and `posefree refine --heldout-of` both use it, so a policy is evaluated on
// exactly the frames it never saw.
#pragma once

#include <string>
#include <vector>

#include "envs/bop_dataset.h"
#include "train/config.h"

namespace posefree {

// The dataset as a run opens it (objects, split folder, min visib).
BopDataset open_training_dataset(const std::filesystem::path& root, const TrainConfig& config);

// The run's objects: run.objects, or every object of the dataset with a mesh. Throws
// std::invalid_argument for an object the dataset does not have.
std::vector<int> training_objects(const BopDataset& dataset, const TrainConfig& config);

// The run's split rule: run.test_fraction, run.holdout, run.holdout_gap, run.validation_fraction,
// run.split_seed.
SplitRule split_rule(const TrainConfig& config);

// The keys that decide which images a run trains on, validates on and holds out (run.objects,
// split, min_visib, test_fraction, holdout, holdout_gap, validation_fraction, split_seed) where
// `a` and `b` differ, as "run.KEY = A (B)", comma-separated; empty when they agree. A resumed
// run must keep them, or images it held out may have been trained on.
std::string split_keys_differing(const TrainConfig& a, const TrainConfig& b);

// Training, validation and held-out annotations of those objects.
Split training_split(const BopDataset& dataset, const TrainConfig& config);

// What a run trains and evaluates on: `dataset` with every run.extra_datasets merged in, its
// own training, validation and held-out annotations (training_split) and the extra datasets'
// annotations of the run's objects (all for training). The pointers point into `merged`.
struct TrainingData {
  BopDataset merged;
  std::vector<int> objects;  // training_objects()
  std::vector<const BopAnnotation*> train, extra, validation, test;
};
TrainingData training_data(const BopDataset& dataset, const TrainConfig& config);

}  // namespace posefree
