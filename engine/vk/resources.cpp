#include "engine/vk/resources.h"

#include <fmt/format.h>

namespace posefree::vulkan {
namespace {

// Allocates memory for `requirements`, checking the heap first so that an oversized batch gets a
// message naming the sizes instead of a bare VK_ERROR_OUT_OF_DEVICE_MEMORY.
vk::raii::DeviceMemory allocate(const Context& ctx, const vk::MemoryRequirements& requirements,
                                uint32_t memory_type, const std::string& what) {
  const vk::DeviceSize heap = ctx.heap_size_of(memory_type);
  if (requirements.size > heap)
    throw VulkanError(fmt::format("{} needs {} but the device's memory heap holds {}: use a "
                                  "smaller batch or resolution",
                                  what, format_bytes(double(requirements.size)),
                                  format_bytes(double(heap))));
  try {
    return vk::raii::DeviceMemory(ctx.device(),
                                  vk::MemoryAllocateInfo{.allocationSize = requirements.size,
                                                         .memoryTypeIndex = memory_type});
  } catch (const vk::SystemError& e) {
    throw VulkanError(fmt::format("allocating {} for {} failed ({}): use a smaller batch or "
                                  "resolution",
                                  format_bytes(double(requirements.size)), what, e.what()));
  }
}

}  // namespace

std::string format_bytes(double bytes) {
  const char* units[] = {"B", "KiB", "MiB", "GiB", "TiB"};
  int unit = 0;
  while (bytes >= 1024.0 && unit < 4) {
    bytes /= 1024.0;
    ++unit;
  }
  return fmt::format("{:.1f} {}", bytes, units[unit]);
}

Buffer::Buffer(const Context& ctx, vk::DeviceSize size, vk::BufferUsageFlags usage, Memory memory,
               const std::string& what)
    : size_(size), device_(&ctx.device()) {
  if (size == 0) throw VulkanError(what + ": cannot create an empty buffer");
  if ((usage & vk::BufferUsageFlagBits::eStorageBuffer) && size > ctx.limits().maxStorageBufferRange)
    throw VulkanError(fmt::format(
        "{} needs {} but the device allows storage buffers of at most {}: use a smaller batch "
        "or resolution",
        what, format_bytes(double(size)), format_bytes(double(ctx.limits().maxStorageBufferRange))));
  buffer_ = vk::raii::Buffer(ctx.device(), vk::BufferCreateInfo{.size = size, .usage = usage});
  const auto requirements = buffer_.getMemoryRequirements();
  using P = vk::MemoryPropertyFlagBits;
  uint32_t type = 0;
  switch (memory) {
    case Memory::kDevice:
      type = ctx.find_memory_type(requirements.memoryTypeBits, P::eDeviceLocal);
      break;
    case Memory::kHostRead:
      type = ctx.find_memory_type(requirements.memoryTypeBits, P::eHostVisible, P::eHostCached);
      break;
    case Memory::kHostWrite:
      type = ctx.find_memory_type(requirements.memoryTypeBits, P::eHostVisible | P::eHostCoherent);
      break;
  }
  memory_ = allocate(ctx, requirements, type, what);
  buffer_.bindMemory(*memory_, 0);
  if (memory != Memory::kDevice) {
    mapped_ = memory_.mapMemory(0, VK_WHOLE_SIZE);
    // Without HOST_COHERENT, flush/invalidate make writes visible across host and device.
    // (Asking find_memory_type would throw for a host-visible type that is not coherent.)
    coherent_ = bool(ctx.memory_type_flags(type) & P::eHostCoherent);
  }
}

void Buffer::invalidate() const {
  if (!mapped_ || coherent_) return;
  device_->invalidateMappedMemoryRanges(
      vk::MappedMemoryRange{.memory = *memory_, .offset = 0, .size = VK_WHOLE_SIZE});
}

void Buffer::flush() const {
  if (!mapped_ || coherent_) return;
  device_->flushMappedMemoryRanges(
      vk::MappedMemoryRange{.memory = *memory_, .offset = 0, .size = VK_WHOLE_SIZE});
}

Image::Image(const Context& ctx, vk::Format format, uint32_t width, uint32_t height,
             vk::ImageUsageFlags usage, const std::string& what, uint32_t layers, bool array_view)
    : width_(width), height_(height), layers_(layers) {
  const auto& limits = ctx.limits();
  if (width == 0 || height == 0) throw VulkanError(what + ": image size must be positive");
  if (width > limits.maxImageDimension2D || height > limits.maxImageDimension2D)
    throw VulkanError(fmt::format("{} needs a {}x{} image but the device allows {}x{}", what, width,
                                  height, limits.maxImageDimension2D, limits.maxImageDimension2D));
  if (layers == 0 || layers > limits.maxImageArrayLayers)
    throw VulkanError(fmt::format("{} needs an image with {} layers but the device allows 1 to {}",
                                  what, layers, limits.maxImageArrayLayers));
  image_ = vk::raii::Image(ctx.device(),
                           vk::ImageCreateInfo{.imageType = vk::ImageType::e2D,
                                               .format = format,
                                               .extent = {width, height, 1},
                                               .mipLevels = 1,
                                               .arrayLayers = layers,
                                               .samples = vk::SampleCountFlagBits::e1,
                                               .tiling = vk::ImageTiling::eOptimal,
                                               .usage = usage,
                                               .initialLayout = vk::ImageLayout::eUndefined});
  const auto requirements = image_.getMemoryRequirements();
  memory_size_ = requirements.size;
  memory_ = allocate(ctx, requirements,
                     ctx.find_memory_type(requirements.memoryTypeBits,
                                          vk::MemoryPropertyFlagBits::eDeviceLocal),
                     what);
  image_.bindMemory(*memory_, 0);
  view_ = vk::raii::ImageView(
      ctx.device(),
      vk::ImageViewCreateInfo{.image = *image_,
                              .viewType = layers > 1 || array_view ? vk::ImageViewType::e2DArray
                                                     : vk::ImageViewType::e2D,
                              .format = format,
                              .subresourceRange = {.aspectMask = vk::ImageAspectFlagBits::eColor,
                                                   .baseMipLevel = 0, .levelCount = 1,
                                                   .baseArrayLayer = 0, .layerCount = layers}});
}

void image_barrier(const vk::raii::CommandBuffer& cmd, const Image& image, vk::ImageLayout from,
                   vk::ImageLayout to, vk::PipelineStageFlags2 src_stage,
                   vk::AccessFlags2 src_access, vk::PipelineStageFlags2 dst_stage,
                   vk::AccessFlags2 dst_access, uint32_t first_layer, uint32_t layer_count) {
  const vk::ImageMemoryBarrier2 barrier{
      .srcStageMask = src_stage,
      .srcAccessMask = src_access,
      .dstStageMask = dst_stage,
      .dstAccessMask = dst_access,
      .oldLayout = from,
      .newLayout = to,
      .srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED,
      .dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED,
      .image = image.handle(),
      .subresourceRange = {.aspectMask = vk::ImageAspectFlagBits::eColor, .baseMipLevel = 0,
                           .levelCount = 1, .baseArrayLayer = first_layer,
                           .layerCount = layer_count}};
  cmd.pipelineBarrier2(vk::DependencyInfo{.imageMemoryBarrierCount = 1,
                                          .pImageMemoryBarriers = &barrier});
}

void memory_barrier(const vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags2 src_stage,
                    vk::AccessFlags2 src_access, vk::PipelineStageFlags2 dst_stage,
                    vk::AccessFlags2 dst_access) {
  const vk::MemoryBarrier2 barrier{.srcStageMask = src_stage, .srcAccessMask = src_access,
                                   .dstStageMask = dst_stage, .dstAccessMask = dst_access};
  cmd.pipelineBarrier2(vk::DependencyInfo{.memoryBarrierCount = 1, .pMemoryBarriers = &barrier});
}


void upload_into(Context& ctx, const Buffer& destination, vk::DeviceSize offset,
                 std::span<const std::byte> bytes) {
  if (bytes.empty()) return;
  if (offset + bytes.size() > destination.size())
    throw VulkanError("upload of " + format_bytes(double(bytes.size())) +
                      " does not fit its destination buffer");
  Buffer staging(ctx, bytes.size(), vk::BufferUsageFlagBits::eTransferSrc, Buffer::Memory::kHostWrite,
                 "staging buffer");
  std::memcpy(staging.mapped<std::byte>().data(), bytes.data(), bytes.size());
  staging.flush();
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    cmd.copyBuffer(staging.handle(), destination.handle(),
                   vk::BufferCopy{.srcOffset = 0, .dstOffset = offset, .size = bytes.size()});
  });
}

vk::raii::BufferView texel_view(const Context& ctx, const Buffer& buffer, vk::Format format) {
  return vk::raii::BufferView(ctx.device(), vk::BufferViewCreateInfo{.buffer = buffer.handle(),
                                                                     .format = format,
                                                                     .offset = 0,
                                                                     .range = VK_WHOLE_SIZE});
}

Buffer upload_buffer(Context& ctx, std::span<const std::byte> bytes, vk::BufferUsageFlags usage,
                     const std::string& what) {
  Buffer buffer(ctx, bytes.size(), usage | vk::BufferUsageFlagBits::eTransferDst,
                Buffer::Memory::kDevice, what);
  upload_into(ctx, buffer, 0, bytes);
  return buffer;
}

}  // namespace posefree::vulkan
