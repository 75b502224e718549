#include "engine/silhouette_order.h"

#include <algorithm>
#include <numeric>
#include <unordered_map>

#include <glm/geometric.hpp>

#include "engine/mesh_lod.h"

namespace posefree {

bool is_closed_surface(const Mesh& mesh) {
  const std::vector<uint32_t> indices = weld_by_position(mesh).indices;
  // Per undirected edge {lo, hi}: the directed edges lo -> hi less those hi -> lo.
  std::unordered_map<uint64_t, int> balance;
  balance.reserve(mesh.indices.size());
  for (size_t t = 0; t < mesh.triangle_count(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t from = indices[3 * t + k], to = indices[3 * t + (k + 1) % 3];
      if (from == to) continue;  // an edge of no length bounds nothing
      const uint64_t key = (uint64_t(std::min(from, to)) << 32) | std::max(from, to);
      balance[key] += from < to ? 1 : -1;
    }
  }
  return std::all_of(balance.begin(), balance.end(), [](const auto& edge) { return edge.second == 0; });
}

std::vector<uint32_t> silhouette_triangle_order(const Mesh& mesh) {
  // Cells: the normal's largest axis and its sign (6 faces of a cube), each face split in 2 x 2
  // by the signs of the other two components. Measured on the ape (docs/engine.md, "One winding
  // of a closed surface"), 4 x 4 per face was no faster.
  const size_t triangles = mesh.triangle_count();
  std::vector<uint8_t> cell(triangles);
  for (size_t t = 0; t < triangles; ++t) {
    const glm::vec3 a = mesh.positions[mesh.indices[3 * t]], b = mesh.positions[mesh.indices[3 * t + 1]],
                    c = mesh.positions[mesh.indices[3 * t + 2]];
    const glm::vec3 n = glm::cross(b - a, c - a), m = glm::abs(n);
    const int axis = m.x >= m.y && m.x >= m.z ? 0 : (m.y >= m.z ? 1 : 2);
    const int face = 2 * axis + (n[axis] < 0.0f ? 1 : 0);
    cell[t] = uint8_t(4 * face + 2 * (n[(axis + 1) % 3] < 0.0f) + (n[(axis + 2) % 3] < 0.0f));
  }
  std::vector<uint32_t> order(triangles);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) { return cell[x] < cell[y]; });
  return order;
}

}  // namespace posefree
