#include "train/data_split.h"

#include <algorithm>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>

namespace posefree {

BopDataset open_training_dataset(const std::filesystem::path& root, const TrainConfig& config) {
  return BopDataset::open({.root = root, .split = config.run.split, .objects = config.run.objects,
                           .min_visib_fract = config.run.min_visib});
}

std::vector<int> training_objects(const BopDataset& dataset, const TrainConfig& config) {
  if (dataset.objects().empty()) throw std::invalid_argument("the dataset has no object with a mesh");
  std::vector<int> ids = config.run.objects;
  if (ids.empty())
    for (const auto& [id, info] : dataset.objects()) ids.push_back(id);
  for (int id : ids)
    if (!dataset.objects().count(id))
      throw std::invalid_argument(fmt::format("object {} of run.objects is not in the dataset", id));
  return ids;
}

SplitRule split_rule(const TrainConfig& config) {
  return {.test_fraction = config.run.test_fraction, .holdout = config.run.holdout,
          .gap_fraction = config.run.holdout_gap, .validation_fraction = config.run.validation_fraction,
          .seed = config.run.split_seed};
}

std::string split_keys_differing(const TrainConfig& a, const TrainConfig& b) {
  std::vector<std::string> keys;
  const auto compare = [&](const char* key, const auto& x, const auto& y) {
    if (x != y) keys.push_back(fmt::format("run.{} = {} ({})", key, x, y));
  };
  const RunConfig &x = a.run, &y = b.run;
  const auto sorted = [](std::vector<int> ids) {  // the split depends on the set, not its order
    std::sort(ids.begin(), ids.end());
    return fmt::format("[{}]", fmt::join(ids, ", "));
  };
  compare("objects", sorted(x.objects), sorted(y.objects));
  compare("split", x.split, y.split);
  compare("min_visib", x.min_visib, y.min_visib);
  compare("test_fraction", x.test_fraction, y.test_fraction);
  compare("holdout", to_string(x.holdout), to_string(y.holdout));
  compare("holdout_gap", x.holdout_gap, y.holdout_gap);
  compare("validation_fraction", x.validation_fraction, y.validation_fraction);
  if (x.holdout == Holdout::kHashed || y.holdout == Holdout::kHashed) compare("split_seed", x.split_seed, y.split_seed);
  return fmt::format("{}", fmt::join(keys, ", "));
}

// `dataset` must be opened as open_training_dataset does (its min visib filter included).
Split training_split(const BopDataset& dataset, const TrainConfig& config) {
  const std::vector<int> objects = training_objects(dataset, config);
  const std::set<int> wanted(objects.begin(), objects.end());
  std::vector<const BopAnnotation*> annotations;
  for (const BopAnnotation* a : dataset.annotations())
    if (wanted.count(a->obj_id)) annotations.push_back(a);
  return split_annotations(annotations, split_rule(config));
}

TrainingData training_data(const BopDataset& dataset, const TrainConfig& config) {
  TrainingData data{dataset, training_objects(dataset, config), {}, {}, {}};
  for (const std::string& spec : config.run.extra_datasets) {
    const size_t colon = spec.rfind(':');
    const bool has_split = colon != std::string::npos && colon > 0 && spec.find('/', colon) == std::string::npos;
    data.merged.merge(BopDataset::open({.root = has_split ? spec.substr(0, colon) : spec,
                                        .split = has_split ? spec.substr(colon + 1) : "train",
                                        .objects = data.objects, .min_visib_fract = config.run.min_visib}));
  }
  // The dataset's own annotations are split exactly as training_split splits them (the split
  // depends on the set of annotations, not on where they are stored); the rest are extra.
  const std::set<int> wanted(data.objects.begin(), data.objects.end());
  std::vector<const BopAnnotation*> own;
  for (const BopAnnotation* a : data.merged.annotations()) {
    if (!wanted.count(a->obj_id)) continue;
    (dataset.find_image(a->scene_id, a->im_id) ? own : data.extra).push_back(a);
  }
  Split split = split_annotations(own, split_rule(config));
  data.train = std::move(split.train);
  data.validation = std::move(split.validation);
  data.test = std::move(split.test);
  return data;
}

}  // namespace posefree
