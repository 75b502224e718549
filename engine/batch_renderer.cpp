#include "engine/batch_renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <string>

#include "engine/gpu_records.h"
#include "engine/shader_library.h"
#include "shaders/gpu_layouts.h"

namespace posefree {
namespace {

using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
using DT = vk::DescriptorType;

vk::raii::Pipeline make_raster_pipeline(const vulkan::Context& ctx, vk::PipelineLayout layout,
                                        bool layered) {
  const auto vert = vulkan::make_shader_module(
      ctx, layered ? shaders::raster_pipeline_layers_vert() : shaders::raster_pipeline_vert());
  const auto frag = vulkan::make_shader_module(ctx, shaders::raster_pipeline_frag());
  const std::array<vk::PipelineShaderStageCreateInfo, 2> stages{
      vk::PipelineShaderStageCreateInfo{.stage = vk::ShaderStageFlagBits::eVertex, .module = *vert, .pName = "main"},
      vk::PipelineShaderStageCreateInfo{.stage = vk::ShaderStageFlagBits::eFragment, .module = *frag, .pName = "main"}};
  const vk::VertexInputBindingDescription binding{0, sizeof(glm::vec3)};
  const vk::VertexInputAttributeDescription attribute{0, 0, vk::Format::eR32G32B32Sfloat, 0};
  const vk::PipelineVertexInputStateCreateInfo vertex_input{.vertexBindingDescriptionCount = 1,
                                                            .pVertexBindingDescriptions = &binding,
                                                            .vertexAttributeDescriptionCount = 1,
                                                            .pVertexAttributeDescriptions = &attribute};
  const vk::PipelineInputAssemblyStateCreateInfo assembly{.topology = vk::PrimitiveTopology::eTriangleList};
  const vk::PipelineViewportStateCreateInfo viewport{.viewportCount = 1, .scissorCount = 1};
  // No culling: masks must not depend on the mesh's winding or on it being closed.
  const vk::PipelineRasterizationStateCreateInfo raster{.polygonMode = vk::PolygonMode::eFill,
                                                        .cullMode = vk::CullModeFlagBits::eNone,
                                                        .frontFace = vk::FrontFace::eCounterClockwise,
                                                        .lineWidth = 1.0f};
  const vk::PipelineMultisampleStateCreateInfo multisample{.rasterizationSamples = vk::SampleCountFlagBits::e1};
  const vk::PipelineDepthStencilStateCreateInfo depth{};
  const vk::PipelineColorBlendStateCreateInfo blend{};
  const std::array dynamic_states{vk::DynamicState::eViewport, vk::DynamicState::eScissor};
  const auto dynamic = vk::PipelineDynamicStateCreateInfo{}.setDynamicStates(dynamic_states);
  const vk::PipelineRenderingCreateInfo rendering{};  // no attachments: the output is the buffer
  return vk::raii::Pipeline(ctx.device(), nullptr,
                            vk::GraphicsPipelineCreateInfo{.pNext = &rendering,
                                                           .stageCount = uint32_t(stages.size()),
                                                           .pStages = stages.data(),
                                                           .pVertexInputState = &vertex_input,
                                                           .pInputAssemblyState = &assembly,
                                                           .pViewportState = &viewport,
                                                           .pRasterizationState = &raster,
                                                           .pMultisampleState = &multisample,
                                                           .pDepthStencilState = &depth,
                                                           .pColorBlendState = &blend,
                                                           .pDynamicState = &dynamic,
                                                           .layout = layout});
}

std::string batch_text(const RendererOptions& o) {
  return std::to_string(o.max_batch) + " hypotheses at " + std::to_string(o.width) + "x" +
         std::to_string(o.height);
}

uint64_t next_renderer_id() {
  static std::atomic<uint64_t> next{1};
  return next++;
}

}  // namespace

vk::DeviceSize BatchRenderer::memory_bytes() const {
  return visibility_.size() + hypotheses_.size() + screen_vertices_.size() + clip_list_.size() +
         large_list_.size();
}

int BatchRenderer::max_batch_for(const vulkan::Context& ctx, int width, int height) {
  const vk::DeviceSize per_hypothesis = vk::DeviceSize(width) * height * sizeof(uint64_t);
  return int(std::min<vk::DeviceSize>(ctx.limits().maxStorageBufferRange / per_hypothesis, 1 << 20));
}

Rasterizer parse_rasterizer(const std::string& name) {
  if (name == "compute") return Rasterizer::kCompute;
  if (name == "pipeline") return Rasterizer::kPipeline;
  if (name == "pipeline_layers") return Rasterizer::kPipelineLayers;
  throw std::invalid_argument("rasteriser '" + name + "' is not compute, pipeline or pipeline_layers");
}

std::string to_string(Rasterizer r) {
  switch (r) {
    case Rasterizer::kCompute: return "compute";
    case Rasterizer::kPipeline: return "pipeline";
    case Rasterizer::kPipelineLayers: return "pipeline_layers";
  }
  return "unknown";
}

// Scratch space per buffer (projected vertices, clip list); batches that need more run in
// several passes within the same submission.
constexpr vk::DeviceSize kScratchBudget = 64ull << 20;

BatchRenderer::BatchRenderer(vulkan::Context& ctx, const RendererOptions& options)
    : options_(options), id_(next_renderer_id()), ctx_(&ctx) {
  if (options.width <= 0 || options.height <= 0 || options.max_batch <= 0)
    throw std::invalid_argument("renderer: width, height and max_batch must be positive");
  if (!(options.near_mm > 0.0f) || !std::isfinite(options.near_mm))
    throw std::invalid_argument("renderer: near plane must be positive and finite (mm)");
  const auto& groups = ctx.limits().maxComputeWorkGroupCount;
  if (uint32_t(options.max_batch) > std::min({groups[0], groups[1], groups[2]}))
    throw std::invalid_argument("renderer: max_batch " + std::to_string(options.max_batch) +
                                " exceeds the device's dispatch limit of " +
                                std::to_string(std::min({groups[0], groups[1], groups[2]})));
  const vk::DeviceSize words = vk::DeviceSize(options.width) * options.height * options.max_batch;
  const vk::DeviceSize limit = ctx.limits().maxStorageBufferRange;
  if (words * sizeof(uint64_t) > limit)
    throw vulkan::VulkanError(
        "renderer: " + batch_text(options) + " need a " +
        vulkan::format_bytes(double(words * sizeof(uint64_t))) +
        " visibility buffer but the device allows storage buffers of " +
        vulkan::format_bytes(double(limit)) + ": use at most " +
        std::to_string(limit / (sizeof(uint64_t) * options.width * options.height)) +
        " hypotheses per submission at this resolution");
  hypotheses_ = vulkan::Buffer(ctx, sizeof(gpu::HypothesisGpu) * options.max_batch,
                               vk::BufferUsageFlagBits::eStorageBuffer,
                               vulkan::Buffer::Memory::kHostWrite, "hypothesis buffer");
  visibility_ = vulkan::Buffer(ctx, words * sizeof(uint64_t),
                               vk::BufferUsageFlagBits::eStorageBuffer |
                                   vk::BufferUsageFlagBits::eTransferDst |
                                   vk::BufferUsageFlagBits::eTransferSrc,
                               vulkan::Buffer::Memory::kDevice,
                               "visibility buffer (" + batch_text(options) + ")");
  if (options.rasterizer == Rasterizer::kCompute)
    create_compute_rasterizer(ctx);
  else
    create_pipeline_rasterizer(ctx);
}

void BatchRenderer::create_compute_rasterizer(vulkan::Context& ctx) {
  const auto storage = [](int n) { return std::vector<DT>(n, DT::eStorageBuffer); };
  transform_ = vulkan::ComputeKernel(ctx, shaders::transform_vertices_comp(), storage(4),
                                     sizeof(gpu::RasterPush));
  // raster_triangles.comp reads the triangles as texels (GpuMeshTable::triangle_texels).
  std::vector<DT> raster_bindings = storage(7);
  raster_bindings[0] = DT::eUniformTexelBuffer;
  raster_ = vulkan::ComputeKernel(ctx, shaders::raster_triangles_comp(), raster_bindings,
                                  sizeof(gpu::RasterPush));
  clip_ = vulkan::ComputeKernel(ctx, shaders::clip_triangles_comp(), storage(7),
                                sizeof(gpu::RasterPush));
  large_ = vulkan::ComputeKernel(ctx, shaders::raster_large_comp(), storage(7),
                                 sizeof(gpu::RasterPush));
  transform_.descriptors().write_buffer(0, hypotheses_);
  raster_.descriptors().write_buffer(1, visibility_);
  raster_.descriptors().write_buffer(4, hypotheses_);
  clip_.descriptors().write_buffer(0, hypotheses_);
  clip_.descriptors().write_buffer(3, visibility_);
  large_.descriptors().write_buffer(0, hypotheses_);
  large_.descriptors().write_buffer(3, visibility_);
}

void BatchRenderer::create_pipeline_rasterizer(vulkan::Context& ctx) {
  const RendererOptions& options = options_;
  if (!ctx.has_fragment_atomics())
    throw vulkan::VulkanError("the pipeline rasteriser needs fragmentStoresAndAtomics and "
                              "geometryShader (gl_PrimitiveID), which '" + ctx.info().name +
                              "' lacks: use the compute rasteriser");
  const bool layered = options.rasterizer == Rasterizer::kPipelineLayers;
  if (layered && !ctx.has_output_layer())
    throw vulkan::VulkanError("the layered pipeline rasteriser needs shaderOutputLayer, which '" +
                              ctx.info().name + "' lacks: use the compute or pipeline rasteriser");
  if (layered && uint32_t(options.max_batch) > ctx.limits().maxFramebufferLayers)
    throw vulkan::VulkanError("renderer: " + batch_text(options) + " need " +
                              std::to_string(options.max_batch) + " framebuffer layers; the device allows " +
                              std::to_string(ctx.limits().maxFramebufferLayers));
  // Layers: every hypothesis' tile is the whole (one-tile) framebuffer of its own layer.
  atlas_ = layered ? plan_atlas(options.width, options.height, 1, std::max(options.width, options.height))
                   : plan_atlas(options.width, options.height, options.max_batch,
                                int(std::min(ctx.limits().maxFramebufferWidth,
                                             ctx.limits().maxFramebufferHeight)));
  descriptors_ = vulkan::DescriptorSet(ctx, {DT::eStorageBuffer, DT::eStorageBuffer},
                                       vk::ShaderStageFlagBits::eVertex | vk::ShaderStageFlagBits::eFragment);
  descriptors_.write_buffer(0, hypotheses_);
  descriptors_.write_buffer(1, visibility_);
  const vk::PushConstantRange push{
      .stageFlags = vk::ShaderStageFlagBits::eVertex | vk::ShaderStageFlagBits::eFragment,
      .offset = 0,
      .size = sizeof(gpu::RasterPush)};
  const vk::DescriptorSetLayout set_layout = descriptors_.layout();
  layout_ = vk::raii::PipelineLayout(
      ctx.device(), vk::PipelineLayoutCreateInfo{.setLayoutCount = 1, .pSetLayouts = &set_layout,
                                                 .pushConstantRangeCount = 1,
                                                 .pPushConstantRanges = &push});
  pipeline_ = make_raster_pipeline(ctx, *layout_, layered);
}

void BatchRenderer::write_hypotheses(const GpuMeshTable& meshes, std::span<const Hypothesis> hypotheses) {
  if (hypotheses.empty()) throw std::invalid_argument("render: the batch is empty");
  if (int(hypotheses.size()) > options_.max_batch)
    throw std::invalid_argument("render: batch of " + std::to_string(hypotheses.size()) +
                                " exceeds the renderer's max_batch of " +
                                std::to_string(options_.max_batch));
  auto out = hypotheses_.mapped<gpu::HypothesisGpu>();
  int max_target = -1;
  batch_meshes_.clear();
  batch_vertices_ = batch_triangles_ = 0;
  for (size_t i = 0; i < hypotheses.size(); ++i) {
    const Hypothesis& h = hypotheses[i];
    check_hypothesis(h, meshes, i);
    max_target = std::max(max_target, h.target);
    batch_meshes_.push_back(h.mesh);
    batch_vertices_ = std::max(batch_vertices_, uint32_t(meshes.vertex_count(h.mesh)));
    batch_triangles_ = std::max(batch_triangles_, uint32_t(meshes.triangle_count(h.mesh)));
    const glm::ivec2 tile = options_.rasterizer == Rasterizer::kPipeline ? atlas_.tile_origin(int(i))
                                                                         : glm::ivec2(0);  // layers: origin
    out[i] = to_gpu(h, tile);
  }
  hypotheses_.flush();
  if (options_.rasterizer == Rasterizer::kCompute) meshes.check_loop_budget(*ctx_, batch_meshes_, "render");
  batch_size_ = int(hypotheses.size());
  max_target_ = max_target;
}

void BatchRenderer::record(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes,
                           std::span<const Hypothesis> hypotheses) {
  // The hypotheses live in one host-visible buffer that the submission reads when it runs, so a
  // second record() before that submission completes would overwrite the first batch.
  if (recorded_in_submission_ == ctx_->submission_count())
    throw std::logic_error("render: record() called twice for one submission; submit the first "
                           "batch (or use a larger max_batch) before recording another");
  recorded_in_submission_ = ctx_->submission_count();
  write_hypotheses(meshes, hypotheses);
  last_mesh_ = &meshes;
  // Earlier passes may still read the buffer; then it is cleared to "empty".
  vulkan::memory_barrier(cmd, S::eComputeShader | S::eCopy, A::eShaderStorageRead | A::eTransferRead,
                         S::eAllTransfer, A::eTransferWrite);
  cmd.fillBuffer(visibility_.handle(), 0,
                 vk::DeviceSize(batch_size_) * options_.width * options_.height * sizeof(uint64_t), 0);
  if (options_.rasterizer == Rasterizer::kCompute)
    record_compute(cmd, meshes);
  else
    record_pipeline(cmd, meshes);
}

int BatchRenderer::hypotheses_per_pass(const GpuMeshTable& meshes) {
  // Per hypothesis: its projected vertices, and room for every triangle in the clip list (the
  // worst case, an object across the near plane at close range, must not drop triangles) and in
  // the large list (each triangle is listed at most once, by the raster or the clip pass), as
  // for the largest mesh of the batch.
  const vk::DeviceSize vertex_bytes = vk::DeviceSize(batch_vertices_) * sizeof(gpu::ScreenVertexGpu);
  const vk::DeviceSize clip_bytes = vk::DeviceSize(batch_triangles_) * 2 * sizeof(uint32_t);
  const vk::DeviceSize budget =
      std::min<vk::DeviceSize>(kScratchBudget, ctx_->limits().maxStorageBufferRange - 16);
  // The clip pass runs one workgroup per 64 listed triangles, at most maxComputeWorkGroupCount[0].
  const vk::DeviceSize clip_groups_per_hypothesis = (batch_triangles_ + 63) / 64;
  const vk::DeviceSize max_by_groups =
      std::max<vk::DeviceSize>(1, ctx_->limits().maxComputeWorkGroupCount[0] / clip_groups_per_hypothesis);
  const int per_pass = int(std::clamp<vk::DeviceSize>(
      std::min(budget / std::max(vertex_bytes, clip_bytes), max_by_groups), 1, options_.max_batch));
  // Safe to reallocate and rebind: every submission is waited for before the next is recorded.
  if (screen_vertices_.size() < per_pass * vertex_bytes) {
    screen_vertices_ = vulkan::Buffer(*ctx_, per_pass * vertex_bytes,
                                      vk::BufferUsageFlagBits::eStorageBuffer,
                                      vulkan::Buffer::Memory::kDevice, "projected vertices");
    transform_.descriptors().write_buffer(2, screen_vertices_);
    raster_.descriptors().write_buffer(2, screen_vertices_);
    large_.descriptors().write_buffer(4, screen_vertices_);
  }
  if (clip_list_.size() < 16 + per_pass * clip_bytes) {
    using U = vk::BufferUsageFlagBits;
    clip_list_ = vulkan::Buffer(*ctx_, 16 + per_pass * clip_bytes,
                                U::eStorageBuffer | U::eIndirectBuffer | U::eTransferDst,
                                vulkan::Buffer::Memory::kDevice, "clip list");
    raster_.descriptors().write_buffer(3, clip_list_);
    clip_.descriptors().write_buffer(4, clip_list_);
    large_list_ = vulkan::Buffer(*ctx_, 16 + per_pass * clip_bytes,
                                 U::eStorageBuffer | U::eIndirectBuffer | U::eTransferDst,
                                 vulkan::Buffer::Memory::kDevice, "large-triangle list");
    raster_.descriptors().write_buffer(6, large_list_);
    clip_.descriptors().write_buffer(6, large_list_);
    large_.descriptors().write_buffer(5, large_list_);
  }
  if (bound_mesh_id_ != meshes.id()) {
    transform_.descriptors().write_buffer(1, meshes.positions());
    transform_.descriptors().write_buffer(3, meshes.mesh_entries());
    raster_.descriptors().write_texel_buffer(0, meshes.triangle_texels());
    raster_.descriptors().write_buffer(5, meshes.mesh_entries());
    clip_.descriptors().write_buffer(1, meshes.positions());
    clip_.descriptors().write_buffer(2, meshes.indices());
    clip_.descriptors().write_buffer(5, meshes.mesh_entries());
    large_.descriptors().write_buffer(1, meshes.positions());
    large_.descriptors().write_buffer(2, meshes.indices());
    large_.descriptors().write_buffer(6, meshes.mesh_entries());
    bound_mesh_id_ = meshes.id();
  }
  return per_pass;
}

void BatchRenderer::record_compute(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes) {
  const int per_pass = hypotheses_per_pass(meshes);
  // One set of dispatches whatever the mix: a workgroup per hypothesis, each looping over its own
  // mesh; the scratch strides are the largest mesh's.
  const uint32_t vertices = batch_vertices_;
  const uint32_t triangles = batch_triangles_;
  vulkan::memory_barrier(cmd, S::eAllTransfer, A::eTransferWrite, S::eComputeShader,
                         A::eShaderStorageRead | A::eShaderStorageWrite);
  for (int first = 0; first < batch_size_; first += per_pass) {
    const int count = std::min(per_pass, batch_size_ - first);
    const gpu::RasterPush push{glm::ivec4(options_.width, options_.height, 0, 0),
                               glm::ivec4(int(triangles), count, first, int(vertices)),
                               glm::vec4(options_.near_mm, 0, 0, 0)};
    // The previous pass still reads the projected vertices and the lists.
    vulkan::memory_barrier(cmd, S::eComputeShader | S::eDrawIndirect,
                           A::eShaderStorageRead | A::eIndirectCommandRead,
                           S::eComputeShader | S::eAllTransfer,
                           A::eShaderStorageWrite | A::eTransferWrite);
    const std::array<uint32_t, 4> empty_clip_list{0, 1, 1, 0};  // dispatch (0, 1, 1), count 0
    cmd.updateBuffer<uint32_t>(clip_list_.handle(), 0, empty_clip_list);
    // Dispatch (0, 1, 0): each entry adds to x up to a row of entries, each row to z, and y is
    // the largest entry's groups of units (shaders/large_list.glsl).
    const std::array<uint32_t, 4> empty_large_list{0, 1, 0, 0};
    cmd.updateBuffer<uint32_t>(large_list_.handle(), 0, empty_large_list);
    transform_.dispatch(cmd, &push, 1, uint32_t(count));
    vulkan::memory_barrier(cmd, S::eComputeShader | S::eAllTransfer,
                           A::eShaderStorageWrite | A::eTransferWrite, S::eComputeShader,
                           A::eShaderStorageRead | A::eShaderStorageWrite);
    raster_.dispatch(cmd, &push, 1, uint32_t(count));
    vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite,
                           S::eComputeShader | S::eDrawIndirect,
                           A::eShaderStorageRead | A::eShaderStorageWrite | A::eIndirectCommandRead);
    clip_.dispatch_indirect(cmd, &push, clip_list_);
    vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite,
                           S::eComputeShader | S::eDrawIndirect,
                           A::eShaderStorageRead | A::eShaderStorageWrite | A::eIndirectCommandRead);
    large_.dispatch_indirect(cmd, &push, large_list_);
  }
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eComputeShader | S::eCopy,
                         A::eShaderStorageRead | A::eTransferRead);
}

void BatchRenderer::record_pipeline(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes) {
  vulkan::memory_barrier(cmd, S::eAllTransfer, A::eTransferWrite, S::eFragmentShader,
                         A::eShaderStorageRead | A::eShaderStorageWrite);
  const bool layered = options_.rasterizer == Rasterizer::kPipelineLayers;
  const glm::ivec2 extent = layered ? glm::ivec2(options_.width, options_.height)
                                    : atlas_.used_extent(batch_size_);
  const vk::Rect2D area{{0, 0}, {uint32_t(extent.x), uint32_t(extent.y)}};
  cmd.beginRendering(vk::RenderingInfo{.renderArea = area,
                                       .layerCount = layered ? uint32_t(batch_size_) : 1u});
  // The viewport is the whole atlas (the vertex shader maps into tiles); the scissor the part used.
  cmd.setViewport(0, vk::Viewport{0.0f, 0.0f, float(atlas_.width()), float(atlas_.height()), 0.0f, 1.0f});
  cmd.setScissor(0, area);
  cmd.bindPipeline(vk::PipelineBindPoint::eGraphics, *pipeline_);
  cmd.bindDescriptorSets(vk::PipelineBindPoint::eGraphics, *layout_, 0, descriptors_.set(), {});
  const gpu::RasterPush push{glm::ivec4(options_.width, options_.height, atlas_.width(), atlas_.height()),
                             glm::ivec4(int(batch_triangles_), batch_size_, 0, int(batch_vertices_)),
                             glm::vec4(options_.near_mm, 0, 0, 0)};
  cmd.pushConstants<gpu::RasterPush>(
      *layout_, vk::ShaderStageFlagBits::eVertex | vk::ShaderStageFlagBits::eFragment, 0, push);
  cmd.bindVertexBuffers(0, meshes.positions().handle(), vk::DeviceSize(0));
  cmd.bindIndexBuffer(meshes.indices().handle(), 0, vk::IndexType::eUint32);
  // One instanced draw per run of consecutive hypotheses with the same mesh; firstInstance keeps
  // gl_InstanceIndex the hypothesis' index in the batch.
  for (int first = 0, end = 0; first < batch_size_; first = end) {
    end = first + 1;
    while (end < batch_size_ && batch_meshes_[end] == batch_meshes_[first]) ++end;
    const gpu::MeshEntryGpu& m = meshes.entry(batch_meshes_[first]);
    cmd.drawIndexed(3 * m.triangle_count, uint32_t(end - first), m.first_index,
                    int32_t(m.first_vertex), uint32_t(first));
  }
  cmd.endRendering();
  vulkan::memory_barrier(cmd, S::eFragmentShader, A::eShaderStorageWrite, S::eComputeShader | S::eCopy,
                         A::eShaderStorageRead | A::eTransferRead);
}

}  // namespace posefree
