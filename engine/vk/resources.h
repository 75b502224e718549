// Buffers and images that own their device memory (one allocation each: the engine makes a few
// large ones, so a sub-allocator would buy nothing here).
#pragma once

#include <cstring>
#include <span>
#include <string>

#include "engine/vk/context.h"

namespace posefree::vulkan {

class Buffer {
 public:
  enum class Memory {
    kDevice,    // device-local; written and read by the GPU only
    kHostRead,  // host-visible, cached where possible: results the CPU reads
    kHostWrite  // host-visible, coherent: inputs the CPU writes every frame
  };

  Buffer() = default;
  // `what` names the buffer in error messages (e.g. "target masks").
  Buffer(const Context& ctx, vk::DeviceSize size, vk::BufferUsageFlags usage, Memory memory,
         const std::string& what);

  vk::Buffer handle() const { return *buffer_; }
  vk::DeviceSize size() const { return size_; }
  bool is_mapped() const { return mapped_ != nullptr; }
  // Host pointer of a host-visible buffer (on lavapipe every buffer is host memory).
  template <typename T>
  std::span<T> mapped() const {
    return {static_cast<T*>(mapped_), size_t(size_ / sizeof(T))};
  }
  // Makes device writes visible to the host on non-coherent memory; no-op on coherent memory.
  void invalidate() const;
  void flush() const;

 private:
  vk::raii::Buffer buffer_{nullptr};
  vk::raii::DeviceMemory memory_{nullptr};
  vk::DeviceSize size_ = 0;
  void* mapped_ = nullptr;
  bool coherent_ = true;
  const vk::raii::Device* device_ = nullptr;
};

// A sampled 2D image (textures) with its view; with layers > 1 (or array_view) a 2D array image
// whose view covers every layer (a sampler2DArray needs an array view even of one layer).
class Image {
 public:
  Image() = default;
  Image(const Context& ctx, vk::Format format, uint32_t width, uint32_t height,
        vk::ImageUsageFlags usage, const std::string& what, uint32_t layers = 1,
        bool array_view = false);

  vk::Image handle() const { return *image_; }
  vk::ImageView view() const { return *view_; }
  uint32_t width() const { return width_; }
  uint32_t height() const { return height_; }
  uint32_t layers() const { return layers_; }
  vk::DeviceSize memory_size() const { return memory_size_; }

 private:
  vk::raii::Image image_{nullptr};
  vk::raii::DeviceMemory memory_{nullptr};
  vk::raii::ImageView view_{nullptr};
  uint32_t width_ = 0, height_ = 0, layers_ = 1;
  vk::DeviceSize memory_size_ = 0;
};

// Layout transition + memory dependency for layers [first_layer, first_layer + layer_count) of an
// image (all of them by default).
void image_barrier(const vk::raii::CommandBuffer& cmd, const Image& image, vk::ImageLayout from,
                   vk::ImageLayout to, vk::PipelineStageFlags2 src_stage,
                   vk::AccessFlags2 src_access, vk::PipelineStageFlags2 dst_stage,
                   vk::AccessFlags2 dst_access, uint32_t first_layer = 0,
                   uint32_t layer_count = VK_REMAINING_ARRAY_LAYERS);

// Global memory dependency (buffers).
void memory_barrier(const vk::raii::CommandBuffer& cmd, vk::PipelineStageFlags2 src_stage,
                    vk::AccessFlags2 src_access, vk::PipelineStageFlags2 dst_stage,
                    vk::AccessFlags2 dst_access);

// Human-readable byte count ("12.5 MiB") for messages and reports.
std::string format_bytes(double bytes);


// A view of all of `buffer` as texels of `format`, for a uniform texel buffer binding (the
// buffer was created with eUniformTexelBuffer usage and holds at most maxTexelBufferElements).
vk::raii::BufferView texel_view(const Context& ctx, const Buffer& buffer, vk::Format format);

// A device-local buffer holding `bytes`, filled through a staging buffer (one blocking submit).
Buffer upload_buffer(Context& ctx, std::span<const std::byte> bytes, vk::BufferUsageFlags usage,
                     const std::string& what);

// Copies `bytes` into an existing device buffer at `offset` through a staging buffer.
void upload_into(Context& ctx, const Buffer& destination, vk::DeviceSize offset,
                 std::span<const std::byte> bytes);

}  // namespace posefree::vulkan
