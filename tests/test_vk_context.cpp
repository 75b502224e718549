#include <gtest/gtest.h>

#include <cstdlib>

#include "engine/vk/context.h"
#include "engine/vk/resources.h"
#include "tests/vk_test_env.h"

namespace posefree {
namespace {

using testing::VulkanTest;

TEST(VulkanDevices, ListsAtLeastOneDevice) {
  const auto devices = vulkan::list_devices();
  ASSERT_FALSE(devices.empty());
  for (const auto& d : devices) EXPECT_FALSE(d.name.empty());
}

TEST(VulkanDevices, SelectsByIndexAndByName) {
  const auto devices = vulkan::list_devices();
  vulkan::Context by_index({.device = "0"});
  EXPECT_EQ(by_index.info().index, 0u);
  // A case-insensitive piece of the name picks the same device.
  std::string piece = devices[0].name.substr(0, 4);
  for (auto& c : piece) c = char(std::toupper(c));
  vulkan::Context by_name({.device = piece});
  EXPECT_EQ(by_name.info().name, devices[0].name);
}

TEST(VulkanDevices, EnvironmentVariableSelectsDevice) {
  ::setenv("POSEFREE_DEVICE", "0", 1);
  vulkan::Context ctx;
  ::unsetenv("POSEFREE_DEVICE");
  EXPECT_EQ(ctx.info().index, 0u);
}

TEST(VulkanDevices, UnknownDeviceIsAClearError) {
  try {
    vulkan::Context ctx({.device = "no-such-gpu-xyz"});
    FAIL() << "expected VulkanError";
  } catch (const vulkan::VulkanError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("no-such-gpu-xyz"), std::string::npos) << what;
    EXPECT_NE(what.find("available"), std::string::npos) << what;
  }
  EXPECT_THROW(vulkan::Context({.device = "99"}), vulkan::VulkanError);
}

TEST_F(VulkanTest, ValidationLayerIsOnAndReportsMisuse) {
  ASSERT_TRUE(ctx().validation_enabled());
  // usage = 0 is invalid (VUID-VkBufferCreateInfo-usage-requiredbitmask): the layer must report it,
  // which proves that a message would fail a test.
  VkBufferCreateInfo info{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
  info.size = 64;
  info.usage = 0;
  VkBuffer buffer = VK_NULL_HANDLE;
  const VkResult result = vkCreateBuffer(*ctx().device(), &info, nullptr, &buffer);
  if (result == VK_SUCCESS) vkDestroyBuffer(*ctx().device(), buffer, nullptr);
  EXPECT_FALSE(ctx().validation_messages().empty());
  ctx().clear_validation_messages();
}

TEST_F(VulkanTest, OversizedBufferIsAClearError) {
  const vk::DeviceSize too_big = vk::DeviceSize(ctx().limits().maxStorageBufferRange) + 1;
  try {
    vulkan::Buffer b(ctx(), too_big, vk::BufferUsageFlagBits::eStorageBuffer,
                     vulkan::Buffer::Memory::kDevice, "test buffer");
    FAIL() << "expected VulkanError";
  } catch (const vulkan::VulkanError& e) {
    EXPECT_NE(std::string(e.what()).find("test buffer"), std::string::npos) << e.what();
  }
}

TEST_F(VulkanTest, UploadRoundTrip) {
  std::vector<uint32_t> data(1000);
  for (size_t i = 0; i < data.size(); ++i) data[i] = uint32_t(i * 7 + 3);
  auto device = vulkan::upload_buffer(ctx(), std::as_bytes(std::span(data)),
                                      vk::BufferUsageFlagBits::eTransferSrc, "upload test");
  vulkan::Buffer host(ctx(), device.size(), vk::BufferUsageFlagBits::eTransferDst,
                      vulkan::Buffer::Memory::kHostRead, "read-back test");
  ctx().submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    cmd.copyBuffer(device.handle(), host.handle(), vk::BufferCopy{0, 0, device.size()});
  });
  host.invalidate();
  const auto back = host.mapped<const uint32_t>();
  EXPECT_TRUE(std::equal(data.begin(), data.end(), back.begin()));
}

}  // namespace
}  // namespace posefree
