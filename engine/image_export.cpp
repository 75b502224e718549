#include "engine/image_export.h"

#include <stdexcept>
#include <string>

#include "engine/mesh_shading.h"
#include "engine/shader_library.h"
#include "shaders/gpu_layouts.h"

namespace posefree {
namespace {

using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
using DT = vk::DescriptorType;

vulkan::Buffer output_buffer(vulkan::Context& ctx, vk::DeviceSize bytes, const std::string& what) {
  return vulkan::Buffer(ctx, bytes, vk::BufferUsageFlagBits::eStorageBuffer,
                        vulkan::Buffer::Memory::kHostRead, what);
}

// Bindings of shaders/export_images.comp; the mesh's shading bindings follow (SHADE_FIRST_BINDING).
enum Binding : uint32_t { kVisibility, kHypotheses, kMaskOut, kDepthOut, kColorOut, kShading };

// What is written is fixed by the selection (export_images.comp's constants); the variants are
// MeshShadingBindings'.
vulkan::ComputeKernel make_kernel(vulkan::Context& ctx, const ExportSelection& what) {
  std::vector<DT> types(kShading, DT::eStorageBuffer);
  MeshShadingBindings::append_types(types);
  return vulkan::ComputeKernel(ctx, shaders::export_images_comp(), types, sizeof(gpu::ExportPush),
                               MeshShadingBindings::variants({what.mask, what.depth, what.color}));
}

}  // namespace

ImageExporter::ImageExporter(vulkan::Context& ctx, const BatchRenderer& renderer,
                             const ExportSelection& what)
    : renderer_(renderer), what_(what), kernel_(make_kernel(ctx, what_)), shading_(ctx, kShading) {
  const auto& opt = renderer.options();
  const vk::DeviceSize pixels = vk::DeviceSize(opt.width) * opt.height * opt.max_batch;
  const std::string batch = " (" + std::to_string(opt.max_batch) + " at " +
                            std::to_string(opt.width) + "x" + std::to_string(opt.height) + ")";
  bind_common(ctx);
  if (what.mask) mask_ = output_buffer(ctx, pixels, "exported masks" + batch);
  if (what.depth) depth_ = output_buffer(ctx, pixels * sizeof(float), "exported depth" + batch);
  if (what.color) color_ = output_buffer(ctx, pixels * 3, "exported colour" + batch);
  auto& d = kernel_.descriptors();
  d.write_buffer(kMaskOut, what.mask ? mask_ : unused_);
  d.write_buffer(kDepthOut, what.depth ? depth_ : unused_);
  d.write_buffer(kColorOut, what.color ? color_ : unused_);
}

ImageExporter::ImageExporter(vulkan::Context& ctx, const BatchRenderer& renderer,
                             const vulkan::Buffer& destination)
    : renderer_(renderer), what_{.mask = true}, kernel_(make_kernel(ctx, what_)),
      shading_(ctx, kShading) {
  bind_common(ctx);
  auto& d = kernel_.descriptors();
  d.write_buffer(kMaskOut, destination);
  d.write_buffer(kDepthOut, unused_);
  d.write_buffer(kColorOut, unused_);
}

void ImageExporter::bind_common(vulkan::Context& ctx) {
  unused_ = vulkan::Buffer(ctx, 16, vk::BufferUsageFlagBits::eStorageBuffer,
                           vulkan::Buffer::Memory::kDevice, "unused export output");
  auto& d = kernel_.descriptors();
  d.write_buffer(kVisibility, renderer_.visibility());
  d.write_buffer(kHypotheses, renderer_.hypotheses());
}

void ImageExporter::record(const vk::raii::CommandBuffer& cmd, int first_slot,
                           const ExportLighting& lighting) {
  record_range(cmd, 0, renderer_.batch_size(), lighting, first_slot);
}

void ImageExporter::record_range(const vk::raii::CommandBuffer& cmd, int first, int count,
                                 const ExportLighting& lighting, int first_slot) {
  const GpuMeshTable* meshes = renderer_.last_mesh();
  if (!meshes) throw std::logic_error("image export: nothing has been rendered yet");
  shading_.bind(kernel_.descriptors(), *meshes);
  count_ = renderer_.batch_size();
  if (first < 0 || count < 1 || first + count > count_)
    throw std::out_of_range("image export: hypotheses " + std::to_string(first) + ".." +
                            std::to_string(first + count - 1) + " are not in the last batch (" +
                            std::to_string(count_) + " rendered)");
  const auto& opt = renderer_.options();
  const gpu::ExportPush push{glm::ivec4(opt.width, opt.height, count, first_slot),
                             glm::ivec4(first, 0, 0, 0),
                             glm::vec4(opt.near_mm, lighting.ambient, lighting.diffuse, 0),
                             glm::vec4(lighting.to_light, 0)};
  kernel_.dispatch(cmd, &push, shade_blocks(opt.width), shade_blocks(opt.height), count,
                   MeshShadingBindings::variant(*meshes));
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eComputeShader | S::eHost,
                         A::eShaderStorageRead | A::eHostRead);
}

ImageBatchView ImageExporter::images() const {
  const auto& opt = renderer_.options();
  ImageBatchView v{count_, opt.width, opt.height, {}, {}, {}};
  const size_t pixels = v.pixels() * count_;
  if (mask_.is_mapped()) {
    mask_.invalidate();
    v.mask = mask_.mapped<const uint8_t>().first(pixels);
  }
  if (depth_.is_mapped()) {
    depth_.invalidate();
    v.depth = depth_.mapped<const float>().first(pixels);
  }
  if (color_.is_mapped()) {
    color_.invalidate();
    v.color = color_.mapped<const uint8_t>().first(3 * pixels);
  }
  return v;
}

vk::DeviceSize ImageExporter::memory_bytes() const {
  return (mask_.is_mapped() ? mask_.size() : 0) + (depth_.is_mapped() ? depth_.size() : 0) +
         (color_.is_mapped() ? color_.size() : 0);
}

}  // namespace posefree
