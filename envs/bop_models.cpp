// The objects of a BOP dataset (envs/bop_models.h): models/models_info.json's entries and
// symmetries, checked, and the objects a caller selects.
#include "envs/bop_models.h"

#include <utility>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <glm/glm.hpp>

#include "envs/bop_json.h"

namespace posefree::bop_models {

namespace fs = std::filesystem;
using bop_json::json, bop_json::Where, bop_json::as_numbers, bop_json::describe, bop_json::entries_by_id,
    bop_json::number, bop_json::numbers, bop_json::read_json;

namespace {

// An optional list of a models_info.json entry.
const json* optional_list(const json& entry, const char* key, const Where& where) {
  const auto it = entry.find(key);
  if (it == entry.end()) return nullptr;
  if (!it->is_array()) where.fail(fmt::format("\"{}\" must be a list, got {}", key, describe(*it)));
  return &*it;
}

// models_info.json's symmetries (BOP): "symmetries_discrete", 4x4 row-major transforms of the
// model frame (translation in mm); "symmetries_continuous", {"axis": [3], "offset": [3] (mm)}.
void read_symmetries(const json& entry, const Where& where, BopObjectInfo& object) {
  if (const json* list = optional_list(entry, "symmetries_discrete", where))
    for (size_t i = 0; i < list->size(); ++i) {
      const auto m = as_numbers<16>((*list)[i], "symmetries_discrete", int(i), where);
      object.symmetries_discrete.push_back(
          pose_from_bop({m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]}, {m[3], m[7], m[11]}));
    }
  if (const json* list = optional_list(entry, "symmetries_continuous", where))
    for (size_t i = 0; i < list->size(); ++i) {
      const json& sym = (*list)[i];
      const auto axis = numbers<3>(sym, "axis", where);
      const auto offset = numbers<3>(sym, "offset", where);
      const glm::dvec3 a{axis[0], axis[1], axis[2]};
      if (!(glm::length(a) > 0))
        where.fail(fmt::format("\"symmetries_continuous\"[{}]: \"axis\" must not be zero", i));
      object.symmetries_continuous.push_back({glm::normalize(a), {offset[0], offset[1], offset[2]}});
    }
}

}  // namespace

std::map<int, BopObjectInfo> read_objects(const fs::path& root) {
  const fs::path path = root / "models" / "models_info.json";
  const json info = read_json(path, "a BOP dataset lists its objects (diameter, extents) there");
  std::map<int, BopObjectInfo> objects;
  for (const auto& [id, entry] : entries_by_id(info, {.file = &path})) {
    const Where where{.file = &path, .obj_id = id};
    BopObjectInfo object{.obj_id = id, .diameter_mm = number(*entry, "diameter", where)};
    if (!(object.diameter_mm > 0)) where.fail("\"diameter\" must be positive");
    object.min = {number(*entry, "min_x", where), number(*entry, "min_y", where),
                  number(*entry, "min_z", where)};
    object.size = {number(*entry, "size_x", where), number(*entry, "size_y", where),
                   number(*entry, "size_z", where)};
    read_symmetries(*entry, where, object);
    object.model = root / "models" / bop_model_file_name(id);
    if (!fs::exists(object.model)) continue;  // its annotations are skipped, with a notice
    const fs::path eval = root / "models_eval" / bop_model_file_name(id);
    if (fs::exists(eval)) object.model_eval = eval;
    objects.emplace(id, std::move(object));
  }
  return objects;
}

std::map<int, BopObjectInfo> select_objects(const std::map<int, BopObjectInfo>& with_mesh,
                                            const std::vector<int>& wanted, const fs::path& root) {
  if (wanted.empty()) return with_mesh;
  std::map<int, BopObjectInfo> out;
  for (const int id : wanted) {
    const auto it = with_mesh.find(id);
    if (it == with_mesh.end()) {
      std::vector<int> ids;  // (not std::views::keys: clang 14, the fuzz build's, rejects it with libstdc++ 12)
      for (const auto& [known, _] : with_mesh) ids.push_back(known);
      throw BopError(fmt::format(
          "object {} was asked for but has no mesh in {} or no entry in its models_info.json; "
          "objects with a mesh: {}",
          id, (root / "models").string(), fmt::join(ids, ", ")));
    }
    out.emplace(id, it->second);
  }
  return out;
}

}  // namespace posefree::bop_models
