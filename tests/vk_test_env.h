// Shared by the Vulkan tests: one context per test binary (device creation is the slow part),
// validation layers on (POSEFREE_VALIDATION=0 turns them off: the training smoke test, whose
// minutes of rendering they would slow down), and a fixture that fails any test during which the
// validation layer printed a message.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "engine/mesh.h"
#include "engine/mesh_lod.h"
#include "engine/vk/context.h"
#include "tests/lmo_data.h"

namespace posefree::testing {

inline vulkan::Context& shared_context() {
  static std::unique_ptr<vulkan::Context> ctx = [] {
    const char* env = std::getenv("POSEFREE_VALIDATION");
    const bool validation = !(env && std::string(env) == "0");
    return std::make_unique<vulkan::Context>(vulkan::ContextOptions{.device = "", .validation = validation});
  }();
  return *ctx;
}

class VulkanTest : public ::testing::Test {
 protected:
  vulkan::Context& ctx() { return shared_context(); }
  void SetUp() override { shared_context().clear_validation_messages(); }
  void TearDown() override {
    const auto messages = shared_context().validation_messages();
    EXPECT_TRUE(messages.empty()) << messages.size() << " validation message(s), first: "
                                  << (messages.empty() ? "" : messages.front());
  }
};

// A mesh of the LM-O sample (tests/lmo_data.h): tests that load one start with
// POSEFREE_SKIP_WITHOUT_LMO().
inline std::string lmo_model(int obj_id) {
  char name[32];
  std::snprintf(name, sizeof(name), "obj_%06d.ply", obj_id);
  return (lmo_dir() / "models" / name).string();
}

// The LINEMOD ape (obj 1, 11,678 triangles) of the LM-O sample, loaded once per test binary.
inline const Mesh& ape() {
  static const Mesh mesh = load_mesh(lmo_model(1));
  return mesh;
}

// The shipped toy figure (assets/toy_figure.ply: 10,352 triangles, vertex colours), loaded once.
inline const Mesh& toy_figure() {
  static const Mesh mesh = load_mesh(std::string(POSEFREE_ASSETS_DIR) + "/toy_figure.ply");
  return mesh;
}

// The real mesh a test that needs one object draws: the ape where the LM-O sample is, else the
// toy figure, so that the comparisons of GPU results with their CPU references run on any clone.
inline const Mesh& object_mesh() { return have_lmo() ? ape() : toy_figure(); }

// A second real mesh with other vertex and triangle counts: LM-O's can (object 5, not a closed
// surface), else the toy figure simplified to 3,000 triangles.
inline const Mesh& second_object_mesh() {
  static const Mesh mesh = have_lmo() ? load_mesh(lmo_model(5)) : simplify_mesh(toy_figure(), 3000);
  return mesh;
}

// A 100 x 100 mm square in the object's z = 0 plane, facing -z (towards a camera looking +z).
inline Mesh camera_facing_square() {
  Mesh quad;
  quad.name = "square";
  quad.positions = {{-50, -50, 0}, {50, -50, 0}, {50, 50, 0}, {-50, 50, 0}};
  quad.normals.assign(4, {0, 0, -1});
  quad.colors.assign(4, {1, 1, 1});
  quad.indices = {0, 1, 2, 0, 2, 3};
  return quad;
}

// A mesh of separate triangles, each given by its three positions (mm).
inline Mesh triangle_soup(const std::vector<std::array<glm::vec3, 3>>& triangles) {
  Mesh mesh;
  mesh.name = "soup";
  for (const auto& t : triangles)
    for (const glm::vec3& v : t) {
      mesh.indices.push_back(uint32_t(mesh.positions.size()));
      mesh.positions.push_back(v);
    }
  mesh.normals.assign(mesh.positions.size(), {0, 0, -1});
  mesh.colors.assign(mesh.positions.size(), {1, 1, 1});
  return mesh;
}

}  // namespace posefree::testing
