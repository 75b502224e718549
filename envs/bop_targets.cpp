#include "envs/bop_targets.h"

#include <fstream>
#include <iterator>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace posefree {

std::vector<BopTarget> read_bop_targets(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw BopError(path.string() + " cannot be read: BOP's test targets (a JSON array) were expected there");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(std::string{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()});
  } catch (const nlohmann::json::exception& e) {
    throw BopError(path.string() + " is not valid JSON (" + e.what() + ")");
  }
  if (!j.is_array()) throw BopError(path.string() + ": expected a JSON array of targets");
  std::vector<BopTarget> out;
  for (size_t i = 0; i < j.size(); ++i) {
    const auto field = [&](const char* key) {
      const nlohmann::json& entry = j[i];
      if (!entry.is_object() || !entry.contains(key) || !entry[key].is_number_integer() || entry[key].get<int64_t>() < 0 ||
          entry[key].get<int64_t>() > 1'000'000'000)
        throw BopError(fmt::format("{}: target {}: \"{}\" must be a non-negative integer", path.string(), i, key));
      return int(entry[key].get<int64_t>());
    };
    out.push_back({field("scene_id"), field("im_id"), field("obj_id"), field("inst_count")});
  }
  return out;
}

TargetSet target_set(const BopDataset& dataset, std::span<const BopTarget> targets) {
  std::map<std::tuple<int, int, int>, int> annotated;  // instances the dataset holds per key
  for (const BopAnnotation* a : dataset.annotations()) ++annotated[{a->scene_id, a->im_id, a->obj_id}];
  TargetSet set;
  for (const BopTarget& t : targets) {
    const std::tuple key{t.scene_id, t.im_id, t.obj_id};
    const auto it = annotated.find(key);
    if (it == annotated.end() || t.inst_count == 0 || !set.keys.insert(key).second) continue;
    set.instances[t.obj_id] += std::min(t.inst_count, it->second);
  }
  return set;
}

size_t keep_targets(std::vector<EpisodeStart>& estimates, const TargetSet& targets) {
  return std::erase_if(estimates, [&](const EpisodeStart& e) {
    const BopAnnotation& a = *e.annotation;
    return !targets.keys.count({a.scene_id, a.im_id, a.obj_id});
  });
}

}  // namespace posefree
