// The headless Vulkan context: instance, one physical device, one queue that does graphics and
// compute, and a reusable command buffer for blocking submissions. No window, no surface.
#pragma once

#include <vulkan/vulkan_raii.hpp>

#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

namespace posefree::vulkan {

// Thrown for a problem with the device or its limits; the message says what to do.
struct VulkanError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ContextOptions {
  // Device to use: an index into the device list or a case-insensitive substring of its name.
  // Empty: the POSEFREE_DEVICE environment variable, else the first discrete GPU, else an
  // integrated one, else any other (lavapipe on a machine without a GPU).
  std::string device;
  // Khronos validation layer; also turned on by POSEFREE_VALIDATION=1. Every message it prints
  // is recorded (see validation_messages) so that tests can fail on any of them.
  bool validation = false;
};

struct DeviceInfo {
  uint32_t index = 0;
  std::string name;
  std::string type;  // "discrete", "integrated", "virtual", "cpu", "other"
  uint32_t api_version = 0;
};

// Lists the Vulkan devices of this machine (for --help style listings and errors).
std::vector<DeviceInfo> list_devices();

class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  ~Context();
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;

  const vk::raii::Device& device() const { return device_; }
  const vk::raii::PhysicalDevice& physical_device() const { return physical_device_; }
  const vk::PhysicalDeviceProperties& properties() const { return properties_; }
  const vk::PhysicalDeviceLimits& limits() const { return properties_.limits; }
  const DeviceInfo& info() const { return info_; }
  bool is_cpu_device() const { return properties_.deviceType == vk::PhysicalDeviceType::eCpu; }
  // Fragment-shader atomics and gl_PrimitiveID, needed by the fixed-function rasteriser only.
  bool has_fragment_atomics() const { return fragment_atomics_; }
  // gl_Layer from the vertex shader, for the layered fixed-function variant only.
  bool has_output_layer() const { return output_layer_; }

  // Memory type with all `required` flags among those allowed by `type_bits`, preferring one
  // that also has `preferred`. Throws VulkanError if none.
  uint32_t find_memory_type(uint32_t type_bits, vk::MemoryPropertyFlags required,
                            vk::MemoryPropertyFlags preferred = {}) const;
  // The property flags of memory type `type` (an index find_memory_type returned).
  vk::MemoryPropertyFlags memory_type_flags(uint32_t type) const {
    return memory_properties_.memoryTypes.at(type).propertyFlags;
  }
  // Size of the heap behind a memory type, for clear "too large for the device" errors.
  vk::DeviceSize heap_size_of(uint32_t memory_type) const;

  // Records commands with `record`, submits them and waits for completion.
  void submit_and_wait(const std::function<void(const vk::raii::CommandBuffer&)>& record);
  // Number of submit_and_wait calls begun so far (identifies the submission being recorded).
  uint64_t submission_count() const { return submissions_; }

  // Validation messages seen so far (warnings and errors), and a way to clear them.
  std::vector<std::string> validation_messages() const;
  void clear_validation_messages();
  bool validation_enabled() const { return validation_enabled_; }

 private:
  struct Messages {
    std::mutex mutex;
    std::vector<std::string> list;
  };
  static VKAPI_ATTR VkBool32 VKAPI_CALL on_validation_message(
      VkDebugUtilsMessageSeverityFlagBitsEXT, VkDebugUtilsMessageTypeFlagsEXT,
      const VkDebugUtilsMessengerCallbackDataEXT* data, void* user);

  bool validation_enabled_ = false;
  bool fragment_atomics_ = false;
  bool output_layer_ = false;
  uint64_t submissions_ = 0;
  std::unique_ptr<Messages> messages_ = std::make_unique<Messages>();
  vk::raii::Context loader_;
  vk::raii::Instance instance_{nullptr};
  vk::raii::DebugUtilsMessengerEXT messenger_{nullptr};
  vk::raii::PhysicalDevice physical_device_{nullptr};
  vk::PhysicalDeviceProperties properties_;
  vk::PhysicalDeviceMemoryProperties memory_properties_;
  DeviceInfo info_;
  uint32_t queue_family_ = 0;
  vk::raii::Device device_{nullptr};
  vk::raii::Queue queue_{nullptr};
  vk::raii::CommandPool command_pool_{nullptr};
  vk::raii::CommandBuffer command_buffer_{nullptr};
  vk::raii::Fence fence_{nullptr};
};

}  // namespace posefree::vulkan
