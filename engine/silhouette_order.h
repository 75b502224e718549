// How the fused silhouette pass (silhouette_stats.comp) reads a mesh's triangles: whether it may
// skip every triangle of one screen winding, and an order in which the triangles it skips come a
// SIMD vector at a time.
//
// Why skipping one winding is exact. Project a mesh to the screen with its vertices snapped as
// the rasteriser snaps them, and count at a sample the triangles that cover it by the top-left
// rule: positive-winding ones minus negative-winding ones. The top-left rule is the same as moving
// the sample by an infinitesimal (e1, e2), 0 < e2 << e1, and testing the open triangles, so that
// count is the winding number of the boundary of the triangles (as an oriented chain) around a
// point on no edge. When every directed edge a -> b is matched by as many b -> a (a closed,
// consistently oriented surface; vertices at one position count as one, since they project to one
// point), that boundary is empty and the count is zero: a sample covered at all is covered by at
// least one triangle of each winding. The silhouette is then the union of the positive-winding
// triangles alone, sample for sample, whichever way the camera looks.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/mesh.h"

namespace posefree {

// True when every directed edge of the mesh's triangles, with vertices at one position taken as
// one (weld_by_position, engine/mesh_lod.h), is matched by as many of its reverse (edges of a
// triangle collapsed by that are skipped).
// Five of LM-O's six meshes are closed; the can (obj 5) has a few holes.
bool is_closed_surface(const Mesh& mesh);

// The mesh's triangles (indices into its triangle list) grouped by the direction of their normal,
// 24 cells of a cube around it, in their own order within a cell. Neighbouring triangles of a
// closed surface mostly face one way, so the SIMD lanes of the silhouette pass, which take
// consecutive triangles, mostly skip together or draw together. The order changes no result:
// the pass ORs coverage into a mask.
std::vector<uint32_t> silhouette_triangle_order(const Mesh& mesh);

}  // namespace posefree
