#include "engine/silhouette_stats.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "engine/gpu_records.h"
#include "engine/shader_library.h"

namespace posefree {
namespace {

using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
using DT = vk::DescriptorType;

constexpr int kMaxMaskWords = 3072;  // silhouette_stats.comp's shared bit mask
// and all of its shared memory: the mask and the reduction's sums.
constexpr uint32_t kSharedBytes = kMaxMaskWords * 4 + 11 * 4;
// Projected vertices of one dispatch; larger batches take several dispatches.
constexpr vk::DeviceSize kProjectedBudget = 64ull << 20;

}  // namespace

bool SilhouetteStats::supports(int width, int height) {
  // The reductions sum pixel coordinates in 32 bits, as MaskReducer's do.
  return width > 0 && height > 0 && int64_t(height) * ((width + 31) / 32) <= kMaxMaskWords &&
         double(width) * height * std::max(width, height) < 4294967296.0;
}

bool SilhouetteStats::supports(const vulkan::Context& ctx, int width, int height) {
  return supports(width, height) && ctx.limits().maxComputeSharedMemorySize >= kSharedBytes;
}

SilhouetteStats::SilhouetteStats(vulkan::Context& ctx, const TargetMasks& targets, int max_batch,
                                 float near_mm)
    : ctx_(ctx), targets_(targets), max_batch_(max_batch), near_mm_(near_mm) {
  if (!supports(targets.width(), targets.height()))
    throw std::invalid_argument("silhouette statistics: a " + std::to_string(targets.width()) + "x" +
                                std::to_string(targets.height()) + " raster exceeds the pass's " +
                                std::to_string(kMaxMaskWords * 32) + "-pixel bit mask");
  if (ctx.limits().maxComputeSharedMemorySize < kSharedBytes)
    throw vulkan::VulkanError("silhouette statistics: the pass needs " + std::to_string(kSharedBytes) +
                              " bytes of shared memory but the device offers " +
                              std::to_string(ctx.limits().maxComputeSharedMemorySize));
  const uint32_t max_groups = ctx.limits().maxComputeWorkGroupCount[0];
  if (max_batch <= 0 || uint32_t(max_batch) > max_groups)
    throw std::invalid_argument("silhouette statistics: max_batch " + std::to_string(max_batch) +
                                " outside 1.." + std::to_string(max_groups));
  if (!(near_mm > 0.0f) || !std::isfinite(near_mm))
    throw std::invalid_argument("silhouette statistics: near plane must be positive and finite (mm)");
  hypotheses_ = vulkan::Buffer(ctx, sizeof(gpu::HypothesisGpu) * max_batch, vk::BufferUsageFlagBits::eStorageBuffer,
                               vulkan::Buffer::Memory::kHostWrite, "silhouette hypotheses");
  stats_ = vulkan::Buffer(ctx, sizeof(gpu::MaskStatsGpu) * max_batch, vk::BufferUsageFlagBits::eStorageBuffer,
                          vulkan::Buffer::Memory::kHostRead, "silhouette statistics");
  // The compute rasteriser's own vertex pass (BatchRenderer): one projection rule, one shader.
  transform_ = vulkan::ComputeKernel(ctx, shaders::transform_vertices_comp(),
                                     std::vector<DT>(4, DT::eStorageBuffer), sizeof(gpu::RasterPush));
  transform_.descriptors().write_buffer(0, hypotheses_);
  kernel_ = vulkan::ComputeKernel(ctx, shaders::silhouette_stats_comp(),
                                  {DT::eStorageBuffer, DT::eUniformTexelBuffer, DT::eUniformTexelBuffer,
                                   DT::eStorageBuffer, DT::eStorageBuffer, DT::eStorageBuffer, DT::eStorageBuffer},
                                  sizeof(gpu::SilhouettePush));
  auto& d = kernel_.descriptors();
  d.write_buffer(0, hypotheses_);
  d.write_buffer(4, targets.bits());
  d.write_buffer(5, stats_);
  d.write_buffer(6, targets.ignore_bits());
}

void SilhouetteStats::record(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes,
                             std::span<const Hypothesis> hypotheses) {
  if (recorded_in_submission_ == ctx_.submission_count())
    throw std::logic_error("silhouette statistics: record() called twice for one submission");
  if (hypotheses.empty() || int(hypotheses.size()) > max_batch_)
    throw std::invalid_argument("silhouette statistics: batch of " + std::to_string(hypotheses.size()) +
                                " outside 1.." + std::to_string(max_batch_));
  auto out = hypotheses_.mapped<gpu::HypothesisGpu>();
  uint32_t max_vertices = 1;
  std::vector<int> used_meshes;
  for (size_t i = 0; i < hypotheses.size(); ++i) {
    check_hypothesis(hypotheses[i], meshes, i);
    if (hypotheses[i].target >= targets_.capacity())
      throw std::invalid_argument("silhouette statistics: hypothesis " + std::to_string(i) + " names target " +
                                  std::to_string(hypotheses[i].target) + " but there are only " +
                                  std::to_string(targets_.capacity()) + " target masks");
    out[i] = to_gpu(hypotheses[i]);
    max_vertices = std::max(max_vertices, uint32_t(meshes.vertex_count(hypotheses[i].mesh)));
    used_meshes.push_back(hypotheses[i].mesh);
  }
  meshes.check_loop_budget(ctx_, used_meshes, "silhouette statistics");
  hypotheses_.flush();
  count_ = int(hypotheses.size());
  bind(meshes, max_vertices);
  recorded_in_submission_ = ctx_.submission_count();
  // Earlier passes may have written the target bits (a store in this submission).
  vulkan::memory_barrier(cmd, S::eComputeShader | S::eAllTransfer, A::eShaderStorageWrite | A::eTransferWrite,
                         S::eComputeShader, A::eShaderStorageRead);
  for (int first = 0; first < count_; first += per_dispatch_) {
    const int count = std::min(per_dispatch_, count_ - first);
    if (first > 0)  // the previous dispatch still reads the projected vertices
      vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderSampledRead, S::eComputeShader,
                             A::eShaderStorageWrite);
    const gpu::RasterPush project{glm::ivec4(targets_.width(), targets_.height(), 0, 0),
                                  glm::ivec4(0, count, first, int(max_vertices)),
                                  glm::vec4(near_mm_, 0, 0, 0)};
    transform_.dispatch(cmd, &project, 1, uint32_t(count));
    vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eComputeShader,
                           A::eShaderSampledRead);
    const gpu::SilhouettePush push{
        glm::ivec4(targets_.width(), targets_.height(), targets_.words_per_row(), targets_.capacity()),
        glm::ivec4(first, int(max_vertices), 0, 0), glm::vec4(near_mm_, 0, 0, 0)};
    kernel_.dispatch(cmd, &push, uint32_t(count));
  }
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eHost, A::eHostRead);
}

void SilhouetteStats::bind(const GpuMeshTable& meshes, uint32_t max_vertices) {
  // Every submission is waited for before the next is recorded, so buffers may be replaced here.
  // A dispatch's projected vertices are one texel buffer: within the scratch budget and the
  // device's texel-buffer limit (128M texels on lavapipe and desktop GPUs, 65,536 at the least).
  const vk::DeviceSize per_hypothesis = vk::DeviceSize(max_vertices) * sizeof(gpu::ScreenVertexGpu);
  const vk::DeviceSize texels = ctx_.limits().maxTexelBufferElements;
  if (max_vertices > texels)
    throw vulkan::VulkanError("silhouette statistics: a mesh of '" + meshes.name() + "' has " +
                              std::to_string(max_vertices) + " vertices but the device reads at most " +
                              std::to_string(texels) + " through a texel buffer: use a LOD");
  const vk::DeviceSize budget = std::min<vk::DeviceSize>(
      {kProjectedBudget, ctx_.limits().maxStorageBufferRange, texels * sizeof(gpu::ScreenVertexGpu)});
  per_dispatch_ = int(std::clamp<vk::DeviceSize>(budget / per_hypothesis, 1, vk::DeviceSize(count_)));
  if (projected_.size() < per_dispatch_ * per_hypothesis) {
    using U = vk::BufferUsageFlagBits;
    projected_ = vulkan::Buffer(ctx_, per_dispatch_ * per_hypothesis, U::eStorageBuffer | U::eUniformTexelBuffer,
                                vulkan::Buffer::Memory::kDevice, "silhouette projected vertices");
    transform_.descriptors().write_buffer(2, projected_);
    projected_view_ = vulkan::texel_view(ctx_, projected_, vk::Format::eR32G32B32A32Sint);
    kernel_.descriptors().write_texel_buffer(1, *projected_view_);
  }
  if (bound_mesh_id_ != meshes.id()) {
    transform_.descriptors().write_buffer(1, meshes.positions());
    transform_.descriptors().write_buffer(3, meshes.mesh_entries());
    kernel_.descriptors().write_texel_buffer(2, meshes.silhouette_triangle_texels());
    kernel_.descriptors().write_buffer(3, meshes.mesh_entries());
    bound_mesh_id_ = meshes.id();
  }
}

std::vector<std::optional<MaskStats>> SilhouetteStats::results() const {
  stats_.invalidate();
  const auto gpu_stats = stats_.mapped<const gpu::MaskStatsGpu>();
  std::vector<std::optional<MaskStats>> out(count_);
  for (int i = 0; i < count_; ++i)
    if (!gpu_stats[i].needs_general_path) out[i] = from_gpu(gpu_stats[i]);
  return out;
}

}  // namespace posefree
