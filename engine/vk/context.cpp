#include "engine/vk/context.h"
#include "engine/text.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <sstream>

namespace posefree::vulkan {
namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

std::string device_type_name(vk::PhysicalDeviceType type) {
  switch (type) {
    case vk::PhysicalDeviceType::eDiscreteGpu: return "discrete";
    case vk::PhysicalDeviceType::eIntegratedGpu: return "integrated";
    case vk::PhysicalDeviceType::eVirtualGpu: return "virtual";
    case vk::PhysicalDeviceType::eCpu: return "cpu";
    default: return "other";
  }
}

// Lower is better: real GPUs first, a CPU implementation last.
int type_rank(vk::PhysicalDeviceType type) {
  switch (type) {
    case vk::PhysicalDeviceType::eDiscreteGpu: return 0;
    case vk::PhysicalDeviceType::eIntegratedGpu: return 1;
    case vk::PhysicalDeviceType::eVirtualGpu: return 2;
    case vk::PhysicalDeviceType::eCpu: return 3;
    default: return 4;
  }
}

bool env_flag(const char* name) {
  const char* v = std::getenv(name);
  return v && std::string(v) != "0" && std::string(v) != "";
}

std::string describe_devices(const std::vector<DeviceInfo>& devices) {
  std::ostringstream out;
  for (const auto& d : devices) out << "\n  [" << d.index << "] " << d.name << " (" << d.type << ")";
  return out.str();
}

}  // namespace

VKAPI_ATTR VkBool32 VKAPI_CALL Context::on_validation_message(
    VkDebugUtilsMessageSeverityFlagBitsEXT, VkDebugUtilsMessageTypeFlagsEXT,
    const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
  auto* messages = static_cast<Messages*>(user);
  const std::string text = data->pMessage ? data->pMessage : "(empty validation message)";
  spdlog::error("Vulkan validation: {}", text);
  std::lock_guard lock(messages->mutex);
  messages->list.push_back(text);
  return VK_FALSE;
}

namespace {

std::vector<DeviceInfo> describe(const std::vector<vk::raii::PhysicalDevice>& devices) {
  std::vector<DeviceInfo> out;
  for (uint32_t i = 0; i < devices.size(); ++i) {
    const auto p = devices[i].getProperties();
    out.push_back({i, p.deviceName.data(), device_type_name(p.deviceType), p.apiVersion});
  }
  return out;
}

uint32_t choose_device(const std::vector<DeviceInfo>& devices,
                       const std::vector<vk::raii::PhysicalDevice>& physical, std::string selector) {
  if (devices.empty())
    throw VulkanError(
        "no Vulkan device found: install a GPU driver or Mesa's lavapipe "
        "(apt-get install mesa-vulkan-drivers)");
  if (selector.empty())
    if (const char* env = std::getenv("POSEFREE_DEVICE")) selector = env;
  if (!selector.empty()) {
    const bool is_index = std::all_of(selector.begin(), selector.end(), ::isdigit);
    if (is_index) {
      const unsigned long index = std::stoul(selector);
      if (index < devices.size()) return uint32_t(index);
    } else {
      for (const auto& d : devices)
        if (lower(d.name).find(lower(selector)) != std::string::npos) return d.index;
    }
    throw VulkanError("no Vulkan device matches '" + selector +
                      "' (--device / POSEFREE_DEVICE); available:" + describe_devices(devices));
  }
  uint32_t best = 0;
  for (uint32_t i = 1; i < devices.size(); ++i)
    if (type_rank(physical[i].getProperties().deviceType) <
        type_rank(physical[best].getProperties().deviceType))
      best = i;
  return best;
}

}  // namespace

std::vector<DeviceInfo> list_devices() {
  vk::raii::Context loader;
  const vk::ApplicationInfo app{.pApplicationName = "posefree", .apiVersion = VK_API_VERSION_1_3};
  vk::raii::Instance instance(loader, vk::InstanceCreateInfo{.pApplicationInfo = &app});
  return describe(vk::raii::PhysicalDevices(instance));
}

Context::Context(const ContextOptions& options) {
  validation_enabled_ = options.validation || env_flag("POSEFREE_VALIDATION");
  std::vector<const char*> layers, extensions;
  if (validation_enabled_) {
    const auto available = loader_.enumerateInstanceLayerProperties();
    const bool found = std::any_of(available.begin(), available.end(), [](const auto& l) {
      return std::string(l.layerName.data()) == kValidationLayer;
    });
    if (!found)
      throw VulkanError(
          "validation requested but VK_LAYER_KHRONOS_validation is not installed "
          "(apt-get install vulkan-validationlayers)");
    layers.push_back(kValidationLayer);
    extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
  }
  const vk::ApplicationInfo app{.pApplicationName = "posefree",
                                .applicationVersion = VK_MAKE_API_VERSION(0, 0, 1, 0),
                                .pEngineName = "posefree",
                                .apiVersion = VK_API_VERSION_1_3};
  // With validation, the synchronisation checks too: a missing barrier is a bug like any other.
  const vk::ValidationFeatureEnableEXT sync_validation =
      vk::ValidationFeatureEnableEXT::eSynchronizationValidation;
  const vk::ValidationFeaturesEXT validation_features{.enabledValidationFeatureCount = 1,
                                                      .pEnabledValidationFeatures = &sync_validation};
  instance_ = vk::raii::Instance(
      loader_, vk::InstanceCreateInfo{.pNext = validation_enabled_ ? &validation_features : nullptr,
                                      .pApplicationInfo = &app,
                                      .enabledLayerCount = uint32_t(layers.size()),
                                      .ppEnabledLayerNames = layers.data(),
                                      .enabledExtensionCount = uint32_t(extensions.size()),
                                      .ppEnabledExtensionNames = extensions.data()});
  if (validation_enabled_) {
    using S = vk::DebugUtilsMessageSeverityFlagBitsEXT;
    using T = vk::DebugUtilsMessageTypeFlagBitsEXT;
    messenger_ = vk::raii::DebugUtilsMessengerEXT(
        instance_, vk::DebugUtilsMessengerCreateInfoEXT{
                       .messageSeverity = S::eWarning | S::eError,
                       .messageType = T::eGeneral | T::eValidation | T::ePerformance,
                       .pfnUserCallback = on_validation_message,
                       .pUserData = messages_.get()});
  }

  vk::raii::PhysicalDevices physical(instance_);
  const auto devices = describe(physical);
  const uint32_t chosen = choose_device(devices, physical, options.device);
  physical_device_ = std::move(physical[chosen]);
  properties_ = physical_device_.getProperties();
  memory_properties_ = physical_device_.getMemoryProperties();
  info_ = devices[chosen];
  if (properties_.apiVersion < VK_API_VERSION_1_3)
    throw VulkanError("Vulkan device '" + info_.name +
                      "' supports only Vulkan " + std::to_string(VK_API_VERSION_MAJOR(properties_.apiVersion)) +
                      "." + std::to_string(VK_API_VERSION_MINOR(properties_.apiVersion)) +
                      "; posefree needs 1.3 (dynamic rendering, synchronization2)");

  const auto families = physical_device_.getQueueFamilyProperties();
  const auto wanted = vk::QueueFlagBits::eGraphics | vk::QueueFlagBits::eCompute;
  auto family = std::find_if(families.begin(), families.end(),
                             [&](const auto& f) { return (f.queueFlags & wanted) == wanted; });
  if (family == families.end())
    throw VulkanError("Vulkan device '" + info_.name + "' has no graphics+compute queue");
  queue_family_ = uint32_t(family - families.begin());

  // Features the passes rely on; all are widely supported (and by lavapipe).
  const auto supported = physical_device_.getFeatures2<vk::PhysicalDeviceFeatures2,
                                                       vk::PhysicalDeviceVulkan12Features,
                                                       vk::PhysicalDeviceVulkan13Features>();
  const auto& f10 = supported.get<vk::PhysicalDeviceFeatures2>().features;
  const auto& f12 = supported.get<vk::PhysicalDeviceVulkan12Features>();
  const auto& f13 = supported.get<vk::PhysicalDeviceVulkan13Features>();
  std::string missing;
  if (!f10.shaderClipDistance) missing += " shaderClipDistance";
  if (!f10.shaderInt64) missing += " shaderInt64";
  if (!f12.storageBuffer8BitAccess) missing += " storageBuffer8BitAccess";
  if (!f12.shaderBufferInt64Atomics) missing += " shaderBufferInt64Atomics";
  if (!f13.dynamicRendering) missing += " dynamicRendering";
  if (!f13.synchronization2) missing += " synchronization2";
  if (!missing.empty())
    throw VulkanError("Vulkan device '" + info_.name + "' lacks required features:" + missing);

  vk::StructureChain<vk::DeviceCreateInfo, vk::PhysicalDeviceFeatures2,
                     vk::PhysicalDeviceVulkan12Features, vk::PhysicalDeviceVulkan13Features>
      chain;
  const float priority = 1.0f;
  const vk::DeviceQueueCreateInfo queue_info{
      .queueFamilyIndex = queue_family_, .queueCount = 1, .pQueuePriorities = &priority};
  chain.get<vk::DeviceCreateInfo>().setQueueCreateInfos(queue_info);
  auto& enable10 = chain.get<vk::PhysicalDeviceFeatures2>().features;
  enable10.shaderClipDistance = VK_TRUE;
  enable10.shaderInt64 = VK_TRUE;
  // Only the fixed-function rasteriser needs these (fragment-shader atomics, gl_PrimitiveID).
  fragment_atomics_ = f10.fragmentStoresAndAtomics && f10.geometryShader;
  enable10.fragmentStoresAndAtomics = fragment_atomics_;
  enable10.geometryShader = fragment_atomics_;
  chain.get<vk::PhysicalDeviceVulkan12Features>().storageBuffer8BitAccess = VK_TRUE;
  // Only the layered variant of the fixed-function rasteriser needs it.
  output_layer_ = f12.shaderOutputLayer;
  chain.get<vk::PhysicalDeviceVulkan12Features>().shaderOutputLayer = f12.shaderOutputLayer;
  chain.get<vk::PhysicalDeviceVulkan12Features>().shaderBufferInt64Atomics = VK_TRUE;
  chain.get<vk::PhysicalDeviceVulkan13Features>().dynamicRendering = VK_TRUE;
  chain.get<vk::PhysicalDeviceVulkan13Features>().synchronization2 = VK_TRUE;
  device_ = vk::raii::Device(physical_device_, chain.get<vk::DeviceCreateInfo>());
  queue_ = device_.getQueue(queue_family_, 0);
  command_pool_ = vk::raii::CommandPool(
      device_, vk::CommandPoolCreateInfo{.flags = vk::CommandPoolCreateFlagBits::eResetCommandBuffer,
                                         .queueFamilyIndex = queue_family_});
  command_buffer_ = std::move(vk::raii::CommandBuffers(
      device_, vk::CommandBufferAllocateInfo{.commandPool = *command_pool_,
                                             .level = vk::CommandBufferLevel::ePrimary,
                                             .commandBufferCount = 1})[0]);
  fence_ = vk::raii::Fence(device_, vk::FenceCreateInfo{});

  spdlog::info("Vulkan device [{}] {} ({}, Vulkan {}.{}){}", info_.index, info_.name, info_.type,
               VK_API_VERSION_MAJOR(properties_.apiVersion),
               VK_API_VERSION_MINOR(properties_.apiVersion),
               validation_enabled_ ? ", validation on" : "");
}

Context::~Context() {
  if (*device_) device_.waitIdle();
}

uint32_t Context::find_memory_type(uint32_t type_bits, vk::MemoryPropertyFlags required,
                                   vk::MemoryPropertyFlags preferred) const {
  int fallback = -1;
  for (uint32_t i = 0; i < memory_properties_.memoryTypeCount; ++i) {
    if (!(type_bits & (1u << i))) continue;
    const auto flags = memory_properties_.memoryTypes[i].propertyFlags;
    if ((flags & required) != required) continue;
    if ((flags & preferred) == preferred) return i;
    if (fallback < 0) fallback = int(i);
  }
  if (fallback < 0)
    throw VulkanError("Vulkan device '" + info_.name + "' has no memory type with flags " +
                      vk::to_string(required));
  return uint32_t(fallback);
}

vk::DeviceSize Context::heap_size_of(uint32_t memory_type) const {
  return memory_properties_.memoryHeaps[memory_properties_.memoryTypes[memory_type].heapIndex].size;
}

void Context::submit_and_wait(const std::function<void(const vk::raii::CommandBuffer&)>& record) {
  ++submissions_;
  command_buffer_.reset();
  command_buffer_.begin(vk::CommandBufferBeginInfo{
      .flags = vk::CommandBufferUsageFlagBits::eOneTimeSubmit});
  record(command_buffer_);
  command_buffer_.end();
  device_.resetFences(*fence_);
  const vk::CommandBuffer cmd = *command_buffer_;
  queue_.submit(vk::SubmitInfo{.commandBufferCount = 1, .pCommandBuffers = &cmd}, *fence_);
  if (device_.waitForFences(*fence_, VK_TRUE, UINT64_MAX) != vk::Result::eSuccess)
    throw VulkanError("waiting for the Vulkan queue failed");
}

std::vector<std::string> Context::validation_messages() const {
  std::lock_guard lock(messages_->mutex);
  return messages_->list;
}

void Context::clear_validation_messages() {
  std::lock_guard lock(messages_->mutex);
  messages_->list.clear();
}

}  // namespace posefree::vulkan
