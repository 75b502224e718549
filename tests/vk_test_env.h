// Shared by the Vulkan tests: one context per test binary (device creation is the slow part),
// validation layers on, and a fixture that fails any test during which the validation layer
// printed a message.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "engine/mesh.h"
#include "engine/vk/context.h"

namespace posefree::testing {

inline vulkan::Context& shared_context() {
  static std::unique_ptr<vulkan::Context> ctx =
      std::make_unique<vulkan::Context>(vulkan::ContextOptions{.device = "", .validation = true});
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

inline std::string lmo_model(int obj_id) {
  char name[32];
  std::snprintf(name, sizeof(name), "/models/obj_%06d.ply", obj_id);
  return std::string(POSEFREE_LMO_DIR) + name;
}

}  // namespace posefree::testing
