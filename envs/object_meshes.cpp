#include "envs/object_meshes.h"

#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine/lod_fidelity.h"

namespace posefree {

ObjectMeshes load_object_meshes(vulkan::Context& ctx, const BopDataset& dataset,
                                std::span<const int> objects, const std::string& lod, int resolution) {
  ObjectMeshes out;
  for (int id : std::set<int>(objects.begin(), objects.end())) {
    const auto it = dataset.objects().find(id);
    if (it == dataset.objects().end())
      throw std::invalid_argument(fmt::format("object {} has no mesh in the dataset (models/obj_{:06d}.ply)", id, id));
    const Mesh full = load_mesh(it->second.model);
    LodChoice choice = make_lod(ctx, full, lod, resolution);
    spdlog::info("object {}: {} of {} triangles drawn (silhouette fidelity {:.3f})", id,
                 choice.mesh.triangle_count(), full.triangle_count(), choice.fidelity.mean_iou);
    out.emplace(id, std::move(choice.mesh));
  }
  return out;
}

MeshTable mesh_table(ObjectMeshes meshes) {
  MeshTable table;
  for (auto& [id, mesh] : meshes) {
    table.entry[id] = int(table.meshes.size());
    table.meshes.push_back(std::move(mesh));
  }
  return table;
}

}  // namespace posefree
