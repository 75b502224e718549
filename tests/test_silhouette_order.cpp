// Which meshes the silhouette pass may draw one winding of (a closed surface), and the order it
// reads their triangles in. That the masks are then unchanged is tested against the general
// path in test_silhouette_stats.cpp.
#include "engine/silhouette_order.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "engine/mesh_lod.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

// A unit cube of 12 triangles, wound outwards; with `split_seams`, each face has its own four
// vertices (as files with per-face normals or colours have them).
Mesh cube(bool split_seams) {
  const glm::vec3 corner[8] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const uint32_t faces[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};
  Mesh mesh;
  mesh.name = "cube";
  if (!split_seams) mesh.positions.assign(corner, corner + 8);
  for (const auto& f : faces) {
    uint32_t v[4];
    for (int k = 0; k < 4; ++k) {
      if (split_seams) {
        v[k] = uint32_t(mesh.positions.size());
        mesh.positions.push_back(corner[f[k]]);
      } else {
        v[k] = f[k];
      }
    }
    mesh.indices.insert(mesh.indices.end(), {v[0], v[1], v[2], v[0], v[2], v[3]});
  }
  mesh.normals.assign(mesh.positions.size(), {0, 0, 1});
  mesh.colors.assign(mesh.positions.size(), {1, 1, 1});
  return mesh;
}

TEST(SilhouetteOrderTest, ClosedSurfacesAreTold) {
  EXPECT_TRUE(is_closed_surface(cube(false)));
  EXPECT_TRUE(is_closed_surface(cube(true)));  // seams: vertices at one position are one
  Mesh holed = cube(true);
  holed.indices.resize(holed.indices.size() - 3);
  EXPECT_FALSE(is_closed_surface(holed));
  Mesh flipped = cube(false);
  std::swap(flipped.indices[1], flipped.indices[2]);  // one triangle wound inwards
  EXPECT_FALSE(is_closed_surface(flipped));
  Mesh doubled = holed;  // a hole patched by the same triangle twice is not closed either
  doubled.indices.insert(doubled.indices.end(), doubled.indices.begin(), doubled.indices.begin() + 3);
  EXPECT_FALSE(is_closed_surface(doubled));
  // A sheet drawn on both sides bounds nothing: each edge is matched by its reverse.
  Mesh sheet = cube(false);
  sheet.indices = {0, 1, 2, 0, 2, 3, 0, 2, 1, 0, 3, 2};
  EXPECT_TRUE(is_closed_surface(sheet));
  Mesh degenerate = cube(false);  // a collapsed triangle adds no boundary
  degenerate.indices.insert(degenerate.indices.end(), {4, 4, 5});
  EXPECT_TRUE(is_closed_surface(degenerate));
}

TEST(SilhouetteOrderTest, TheShippedFigureIsClosed) {
  EXPECT_TRUE(is_closed_surface(load_mesh(std::string(POSEFREE_ASSETS_DIR) + "/toy_figure.ply")));
}

TEST(SilhouetteOrderTest, LmoMeshesAreClosedButTheCan) {
  POSEFREE_SKIP_WITHOUT_LMO();
  for (int object : {1, 6, 8, 9, 11})
    EXPECT_TRUE(is_closed_surface(load_mesh(testing::lmo_model(object)))) << "object " << object;
  EXPECT_FALSE(is_closed_surface(load_mesh(testing::lmo_model(5))));  // the can has holes
}

TEST(SilhouetteOrderTest, OrderIsAPermutationGroupedByNormal) {
  const Mesh mesh = cube(true);
  std::vector<uint32_t> order = silhouette_triangle_order(mesh);
  ASSERT_EQ(order.size(), mesh.triangle_count());
  // Each face's two triangles share a normal, so they come next to each other.
  for (size_t k = 0; k < order.size(); k += 2) EXPECT_EQ(order[k] / 2, order[k + 1] / 2) << k;
  std::sort(order.begin(), order.end());
  std::vector<uint32_t> all(mesh.triangle_count());
  std::iota(all.begin(), all.end(), 0u);
  EXPECT_EQ(order, all);
}

}  // namespace
}  // namespace posefree
