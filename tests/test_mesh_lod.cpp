#include "engine/mesh_lod.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tests/lmo_data.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

const fs::path kApe = testing::lmo_dir() / "models" / "obj_000001.ply";
const fs::path kToyFigure = fs::path(POSEFREE_ASSETS_DIR) / "toy_figure.ply";

// The simplified outline may move inwards or outwards by `fraction` of the bounds' diagonal.
void expect_bounds_close(const Mesh& simplified, const Mesh& original, float fraction = 0.02f) {
  const Bounds a = mesh_bounds(simplified), b = mesh_bounds(original);
  const float tolerance = fraction * glm::distance(b.min, b.max);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(a.min[k], b.min[k], tolerance) << original.name << " axis " << k;
    EXPECT_NEAR(a.max[k], b.max[k], tolerance) << original.name << " axis " << k;
  }
}

void expect_simplified_to(const Mesh& original, size_t budget) {
  const Mesh lod = simplify_mesh(original, budget);
  std::printf("%s: %zu -> %zu triangles, %zu vertices (budget %zu)\n", original.name.c_str(),
              original.triangle_count(), lod.triangle_count(), lod.vertex_count(), budget);
  EXPECT_LE(lod.triangle_count(), budget * 12 / 10) << original.name;
  EXPECT_GE(lod.triangle_count(), budget / 4) << original.name;
  EXPECT_NO_THROW(validate_mesh(lod));
  EXPECT_EQ(lod.name, original.name);
  EXPECT_EQ(lod.normals.size(), lod.vertex_count());
  EXPECT_EQ(lod.colors.size(), lod.vertex_count());
  EXPECT_LT(lod.vertex_count(), original.vertex_count());
  expect_bounds_close(lod, original);
  // Ordered by longest edge, which the compute passes rely on for speed (mesh_lod.h).
  const auto longest_edge = [&](size_t t) {
    const glm::vec3 a = lod.positions[lod.indices[3 * t]], b = lod.positions[lod.indices[3 * t + 1]],
                    c = lod.positions[lod.indices[3 * t + 2]];
    return std::max({glm::length(b - a), glm::length(c - b), glm::length(a - c)});
  };
  size_t out_of_order = 0;
  for (size_t t = 1; t < lod.triangle_count(); ++t) out_of_order += longest_edge(t) < longest_edge(t - 1);
  EXPECT_EQ(out_of_order, 0u) << original.name;
}

TEST(MeshLod, BudgetFollowsResolution) {
  EXPECT_EQ(lod_triangle_budget(128), 1024u);
  EXPECT_EQ(lod_triangle_budget(16), 256u);
  EXPECT_EQ(lod_triangle_budget(0), 256u);
  EXPECT_LE(lod_triangle_budget(64), lod_triangle_budget(128));
  EXPECT_LE(lod_triangle_budget(128), lod_triangle_budget(256));
}

TEST(MeshLod, ApeAtRasterBudgets) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const Mesh ape = load_mesh(kApe);
  for (int resolution : {64, 128, 256}) expect_simplified_to(ape, lod_triangle_budget(resolution));
}

TEST(MeshLod, ApeKeepsColours) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const Mesh ape = load_mesh(kApe);
  const Mesh lod = simplify_mesh(ape, lod_triangle_budget(128));
  size_t white = 0;
  for (const glm::vec3& c : lod.colors) white += c == glm::vec3(1.0f);
  EXPECT_LT(white, lod.vertex_count() / 2);
}

// Every triangle with its own three vertices: all edges are seams, as in a mesh whose colours or
// texcoords are split per face. Welding by position must still let the simplifier work.
TEST(MeshLod, SeamsDoNotBlockSimplification) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const Mesh ape = load_mesh(kApe);
  Mesh split;
  split.name = "split_ape";
  for (uint32_t i : ape.indices) {
    split.indices.push_back(static_cast<uint32_t>(split.positions.size()));
    split.positions.push_back(ape.positions[i]);
    split.normals.push_back(ape.normals[i]);
    split.colors.push_back(ape.colors[i]);
  }
  expect_simplified_to(split, lod_triangle_budget(128));
}

// A sphere with bumps higher than the error bound of the careful pass: that stalls at about 1.4x
// the target, and the clustering fallback must bring the count down without losing the shape.
TEST(MeshLod, BumpySphereNeedsTheFallback) {
  Mesh bumpy;
  bumpy.name = "bumpy_sphere";
  constexpr int kAround = 160, kPoleToPole = 80;
  constexpr float kPi = 3.14159265f;
  for (int j = 0; j <= kPoleToPole; ++j)
    for (int i = 0; i < kAround; ++i) {
      const float theta = kPi * j / kPoleToPole, phi = 2 * kPi * i / kAround;
      const glm::vec3 dir(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                          std::cos(theta));
      bumpy.positions.push_back(dir * (40.0f + 8.0f * std::sin(12 * theta) * std::sin(12 * phi)));
      bumpy.normals.push_back(dir);  // not the true normal, but unit: enough here
      bumpy.colors.push_back(glm::vec3(0.5f) + 0.5f * dir * dir);
    }
  for (uint32_t j = 0; j < kPoleToPole; ++j)
    for (uint32_t i = 0; i < kAround; ++i) {
      const uint32_t a = j * kAround + i, b = j * kAround + (i + 1) % kAround;
      bumpy.indices.insert(bumpy.indices.end(), {a, a + kAround, b, b, a + kAround, b + kAround});
    }
  const Mesh lod = simplify_mesh(bumpy, 512);
  std::printf("bumpy sphere: %zu -> %zu triangles\n", bumpy.triangle_count(), lod.triangle_count());
  EXPECT_LE(lod.triangle_count(), 512u * 12 / 10);
  EXPECT_GE(lod.triangle_count(), 512u / 2);
  EXPECT_NO_THROW(validate_mesh(lod));
  expect_bounds_close(lod, bumpy, 0.05f);  // the fallback's error bound is looser by design
}

TEST(MeshLod, ToyFigure) { expect_simplified_to(load_mesh(kToyFigure), lod_triangle_budget(128)); }

TEST(MeshLod, TargetAboveTriangleCountKeepsTheMesh) {
  POSEFREE_SKIP_WITHOUT_LMO();
  const Mesh ape = load_mesh(kApe);
  const Mesh same = simplify_mesh(ape, ape.triangle_count() + 1);
  EXPECT_EQ(same.positions, ape.positions);
  EXPECT_EQ(same.indices, ape.indices);
  EXPECT_EQ(same.colors, ape.colors);
  EXPECT_EQ(simplify_mesh(ape, ape.triangle_count()).indices, ape.indices);
}

}  // namespace
}  // namespace posefree
