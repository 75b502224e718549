// The meshes an environment or a refiner draws, one per object id: each the LOD of the dataset's
// model that keeps its silhouette at the reward frame's resolution (engine/lod_fidelity.h). All
// of them go to the device as one mesh table, so a batch of any mix of objects is one submission.
#pragma once

#include <map>
#include <span>
#include <string>
#include <vector>

#include "engine/mesh.h"
#include "engine/vk/context.h"
#include "envs/bop_dataset.h"

namespace posefree {

using ObjectMeshes = std::map<int, Mesh>;  // by BOP obj_id

// The meshes of `objects` (repeats allowed) from the dataset's models, each through make_lod
// (`lod`: "none", "auto" or a triangle count; `resolution`: the larger side of the raster).
// Throws std::invalid_argument naming an object the dataset has no mesh for; MeshError for a
// mesh file that cannot be read.
ObjectMeshes load_object_meshes(vulkan::Context& ctx, const BopDataset& dataset,
                                std::span<const int> objects, const std::string& lod, int resolution);

// The same meshes as the device takes them: one table (GpuMeshTable's input, in obj_id order)
// and each object's entry in it (a hypothesis's mesh index).
struct MeshTable {
  std::vector<Mesh> meshes;
  std::map<int, int> entry;  // obj_id -> index into meshes
};
MeshTable mesh_table(ObjectMeshes meshes);

}  // namespace posefree
