// BOP's test targets (test_targets_bop19.json at a dataset's root): the object instances the
// benchmark counts, per image and object, and how many. Its average recalls are over them: an
// instance without an estimate counts as missed.
#pragma once

#include <filesystem>
#include <map>
#include <set>
#include <span>
#include <tuple>
#include <vector>

#include "envs/bop_dataset.h"
#include "envs/episode_source.h"

namespace posefree {

struct BopTarget {
  int scene_id = 0, im_id = 0, obj_id = 0;
  int inst_count = 0;  // instances of obj_id in the image that count
};

// Reads a targets file: a JSON array of {"scene_id", "im_id", "obj_id", "inst_count"}. Throws
// BopError naming the file and the entry for anything else.
std::vector<BopTarget> read_bop_targets(const std::filesystem::path& path);

// The targets as the evaluation uses them, restricted to the dataset (its images and objects
// after its filters): which (scene, image, object) count, and how many instances per object
// (inst_count, or fewer where the dataset holds fewer).
struct TargetSet {
  std::set<std::tuple<int, int, int>> keys;
  std::map<int, int> instances;  // obj_id -> target instances

  int total() const {  // target instances of every object
    int n = 0;
    for (const auto& [obj_id, count] : instances) n += count;
    return n;
  }
};
TargetSet target_set(const BopDataset& dataset, std::span<const BopTarget> targets);

// The estimates of target keys alone; the number left out is returned.
size_t keep_targets(std::vector<EpisodeStart>& estimates, const TargetSet& targets);

}  // namespace posefree
