// The objects of a BOP dataset (internal to envs/bop_*.cpp): models/models_info.json with the
// symmetries, which objects have a mesh, and the selection a caller asks for.
#pragma once

#include <filesystem>
#include <map>
#include <vector>

#include "envs/bop_dataset.h"

namespace posefree::bop_models {

// models_info.json's objects that have a mesh in models/, by id.
std::map<int, BopObjectInfo> read_objects(const std::filesystem::path& root);

// The objects the caller asked for; all of them must have a mesh.
std::map<int, BopObjectInfo> select_objects(const std::map<int, BopObjectInfo>& with_mesh,
                                            const std::vector<int>& wanted,
                                            const std::filesystem::path& root);

}  // namespace posefree::bop_models
