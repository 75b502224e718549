// Levels of detail for mask rendering: a silhouette needs far fewer triangles than a scanned mesh,
// and on a CPU rasteriser the cost follows the triangle count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "engine/mesh.h"

namespace posefree {

// Simplifies `mesh` (meshoptimizer) towards `target_triangles` triangles. Attributes are kept
// on the surviving vertices. The triangles come ordered by their longest edge (the compute
// passes run faster so: docs/engine.md, "Level of detail for masks"). Returns the mesh
// unchanged if it already has no more triangles.
Mesh simplify_mesh(const Mesh& mesh, size_t target_triangles);

// The mesh's triangles over its vertices merged by position, so that seams in colours, normals or
// texcoords (duplicated vertices) neither pin the simplifier nor open a closed surface
// (engine/silhouette_order.h). `source[w]` is an original vertex at welded position w, whose
// attributes the welded vertex takes.
struct WeldedMesh {
  std::vector<glm::vec3> positions;
  std::vector<uint32_t> indices;  // 3 per triangle, into positions
  std::vector<uint32_t> source;
};
WeldedMesh weld_by_position(const Mesh& mesh);

// Triangle budget matched to a square raster of `resolution` pixels: about as many triangles as
// there are pixels along the silhouette of an object that fills the raster, times a safety factor.
size_t lod_triangle_budget(int resolution);

}  // namespace posefree
