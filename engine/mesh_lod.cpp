#include "engine/mesh_lod.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <vector>

#include <fmt/format.h>
#include <meshoptimizer.h>
#include <spdlog/spdlog.h>

namespace posefree {
namespace {

// Error bound for the topology-preserving pass, relative to the mesh extent. Generous on purpose:
// a mask at a few hundred pixels cannot show a 5% deviation of interior detail, and a tight bound
// would stop the simplifier long before the triangle target.
constexpr float kTargetError = 0.05f;
// The grid-clustering fallback runs only where the careful pass stays above kFallbackAbove times
// the target (bumps or clutter everywhere). Its bound is looser because its grid search moves in
// coarse steps: on bumpy test spheres a bound of 0.2 gave a measured error of about 0.06, while
// 0.1 left it stuck above the careful pass. A result under half the target is refused: that much
// undershoot costs more outline than the extra triangles would cost time.
constexpr float kFallbackError = 0.2f;
constexpr double kFallbackAbove = 1.2;

constexpr uint32_t kUnused = std::numeric_limits<uint32_t>::max();

}  // namespace

WeldedMesh weld_by_position(const Mesh& mesh) {
  const size_t n = mesh.vertex_count();
  std::vector<uint32_t> remap(n);
  const size_t unique =
      meshopt_generateVertexRemap(remap.data(), mesh.indices.data(), mesh.indices.size(),
                                  mesh.positions.data(), n, sizeof(glm::vec3));
  WeldedMesh w;
  w.indices.resize(mesh.indices.size());
  meshopt_remapIndexBuffer(w.indices.data(), mesh.indices.data(), mesh.indices.size(),
                           remap.data());
  w.positions.resize(unique);
  meshopt_remapVertexBuffer(w.positions.data(), mesh.positions.data(), n, sizeof(glm::vec3),
                            remap.data());
  w.source.resize(unique);
  for (size_t i = n; i-- > 0;)  // backwards, so the first original vertex of each position wins
    if (remap[i] != kUnused) w.source[remap[i]] = static_cast<uint32_t>(i);
  return w;
}

namespace {

// meshopt_simplify keeps the topology and stops at the error bound; where that leaves far too
// many triangles, meshopt_simplifySloppy clusters vertices regardless of topology.
std::vector<uint32_t> simplified_indices(const WeldedMesh& w, size_t target_triangles) {
  const size_t target_indices = target_triangles * 3;
  const float* xyz = &w.positions[0].x;
  std::vector<uint32_t> out(w.indices.size());
  out.resize(meshopt_simplify(out.data(), w.indices.data(), w.indices.size(), xyz,
                              w.positions.size(), sizeof(glm::vec3), target_indices, kTargetError,
                              0, nullptr));
  if (out.size() <= target_indices * kFallbackAbove) return out;

  std::vector<uint32_t> sloppy(w.indices.size());
  sloppy.resize(meshopt_simplifySloppy(sloppy.data(), w.indices.data(), w.indices.size(), xyz,
                                       w.positions.size(), sizeof(glm::vec3), target_indices,
                                       kFallbackError, nullptr));
  const bool better = sloppy.size() < out.size() && sloppy.size() * 2 >= target_indices;
  return better ? sloppy : out;
}

bool degenerate(const WeldedMesh& w, uint32_t a, uint32_t b, uint32_t c) {
  if (a == b || b == c || a == c) return true;
  const glm::vec3 normal =
      glm::cross(w.positions[b] - w.positions[a], w.positions[c] - w.positions[a]);
  return normal == glm::vec3(0.0f);
}

// The triangles of `indices` ordered by their longest edge, shortest first (ties in their order).
// The compute passes hand consecutive triangles to the lanes of one SIMD vector, and a vector runs
// as many row steps as its tallest triangle, so a vector of triangles of one size wastes fewer
// lanes. Before compact(), so that the vertices are numbered in the new order of first use.
std::vector<uint32_t> by_longest_edge(const WeldedMesh& w, const std::vector<uint32_t>& indices) {
  const size_t triangles = indices.size() / 3;
  std::vector<float> longest(triangles);
  for (size_t t = 0; t < triangles; ++t) {
    const glm::vec3 a = w.positions[indices[3 * t]], b = w.positions[indices[3 * t + 1]],
                    c = w.positions[indices[3 * t + 2]];
    longest[t] = std::max({glm::length(b - a), glm::length(c - b), glm::length(a - c)});
  }
  std::vector<uint32_t> order(triangles);
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(),
                   [&](uint32_t x, uint32_t y) { return longest[x] < longest[y]; });
  std::vector<uint32_t> out;
  out.reserve(3 * triangles);
  for (uint32_t t : order) out.insert(out.end(), indices.begin() + 3 * t, indices.begin() + 3 * t + 3);
  return out;
}

// Builds the result from the surviving welded vertices, in order of first use, with the
// attributes of their source vertices.
Mesh compact(const Mesh& mesh, const WeldedMesh& w, const std::vector<uint32_t>& indices) {
  Mesh out;
  out.name = mesh.name;
  out.texture = mesh.texture;
  std::vector<uint32_t> new_index(w.positions.size(), kUnused);
  for (size_t t = 0; t + 2 < indices.size(); t += 3) {
    if (degenerate(w, indices[t], indices[t + 1], indices[t + 2])) continue;
    for (size_t k = t; k < t + 3; ++k) {
      uint32_t& v = new_index[indices[k]];
      if (v == kUnused) {
        const uint32_t s = w.source[indices[k]];
        v = static_cast<uint32_t>(out.positions.size());
        out.positions.push_back(mesh.positions[s]);
        out.normals.push_back(mesh.normals[s]);
        out.colors.push_back(mesh.colors[s]);
        if (!mesh.texcoords.empty()) out.texcoords.push_back(mesh.texcoords[s]);
      }
      out.indices.push_back(v);
    }
  }
  return out;
}

}  // namespace

Mesh simplify_mesh(const Mesh& mesh, size_t target_triangles) {
  if (mesh.triangle_count() <= target_triangles) return mesh;
  validate_mesh(mesh);  // meshoptimizer trusts the indices
  const WeldedMesh welded = weld_by_position(mesh);
  Mesh out = compact(mesh, welded, by_longest_edge(welded, simplified_indices(welded, target_triangles)));
  if (out.triangle_count() == 0)
    throw MeshError(fmt::format("simplifying mesh '{}' to {} triangles left none", mesh.name,
                                target_triangles));
  spdlog::debug("simplified mesh '{}': {} -> {} triangles (target {})", mesh.name,
                mesh.triangle_count(), out.triangle_count(), target_triangles);
  return out;
}

// An object that fills an R x R raster has an outline of about pi * R pixels (a disc of diameter
// R). Only part of a closed mesh's triangles lie along its outline, and a simplifier spends some
// on interior detail, so the budget allows about 2.5 triangles per outline pixel: 8 R in all,
// and never fewer than 256 so that small rasters still get a recognisable shape.
size_t lod_triangle_budget(int resolution) {
  return std::max<size_t>(256, 8 * static_cast<size_t>(std::max(resolution, 0)));
}

}  // namespace posefree
