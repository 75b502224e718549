#include "envs/observation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include <fmt/format.h>

#include "engine/shader_library.h"
#include "engine/text.h"
#include "shaders/gpu_layouts.h"

namespace posefree {
namespace {

using S = vk::PipelineStageFlagBits2;
using A = vk::AccessFlagBits2;
using DT = vk::DescriptorType;

using gpu::ComposePush;
using gpu::ComposeRequestGpu;

// Bindings of shaders/compose_state.comp; the mesh's shading bindings follow (SHADE_FIRST_BINDING).
enum Binding : uint32_t {
  kRequests, kVisibility, kHypotheses, kObserved, kStates, kTargets, kTargetCrops, kShading
};

// The target channel and the crops are fixed by the configuration (compose_state.comp's
// constants); the variants are MeshShadingBindings'.
vulkan::ComputeKernel make_kernel(const vulkan::Context& ctx, const ObservationConfig& config) {
  std::vector<DT> types(kShading, DT::eStorageBuffer);
  types[kObserved] = DT::eCombinedImageSampler;
  MeshShadingBindings::append_types(types);
  const bool mask_channel = config.target_channel == TargetChannel::kMask;
  return vulkan::ComputeKernel(
      ctx, shaders::compose_state_comp(), types, sizeof(ComposePush),
      MeshShadingBindings::variants({mask_channel, config.target_crops, config.box_coverage}));
}

const ObservationConfig& checked(const ObservationConfig& config, int capacity, int image_width,
                                 int image_height, const TargetMasks* targets) {
  if (config.width <= 0 || config.height <= 0 || config.max_batch < 0)
    throw std::invalid_argument(fmt::format(
        "observation: state size {}x{} must be positive and max_batch ({}) not negative",
        config.width, config.height, config.max_batch));
  if (capacity <= 0) throw std::invalid_argument("observation: capacity must be positive");
  if (image_width <= 0 || image_height <= 0)
    throw std::invalid_argument(fmt::format("observation: image size {}x{} must be positive",
                                            image_width, image_height));
  if ((config.target_channel == TargetChannel::kMask || config.target_crops) &&
      (!targets || targets->capacity() < capacity))
    throw std::invalid_argument(fmt::format(
        "observation: {} the target masks of all {} slots ({})",
        config.target_channel == TargetChannel::kMask ? "the mask target channel needs"
                                                      : "the target crops need",
        capacity, targets ? fmt::format("given {}", targets->capacity()) : "none given"));
  return config;
}

// The state batch is one storage buffer: refuse, naming the sizes, a capacity it cannot hold.
vulkan::Buffer make_states(const vulkan::Context& ctx, const ObservationConfig& config,
                           int capacity) {
  const vk::DeviceSize row = vk::DeviceSize(config.width) * config.height * kStateChannels;
  const vk::DeviceSize limit = ctx.limits().maxStorageBufferRange;
  const std::string what = fmt::format("observation: {} states of {}x{}x{} bytes", capacity,
                                       config.width, config.height, kStateChannels);
  if (row * capacity > limit)
    throw vulkan::VulkanError(fmt::format(
        "{} need {} but the device allows storage buffers of at most {}: use a capacity of at "
        "most {} at this state size",
        what, vulkan::format_bytes(double(row * capacity)), vulkan::format_bytes(double(limit)),
        limit / row));
  return vulkan::Buffer(ctx, row * capacity, vk::BufferUsageFlagBits::eStorageBuffer,
                        vulkan::Buffer::Memory::kHostRead, what);
}

RendererOptions renderer_options(const vulkan::Context& ctx, const ObservationConfig& config,
                                 int capacity) {
  const int device_max = BatchRenderer::max_batch_for(ctx, config.width, config.height);
  const int batch = config.max_batch > 0 ? config.max_batch : std::max(device_max, 1);
  return {.width = config.width, .height = config.height, .max_batch = std::min(batch, capacity)};
}

bool finite_positive(double v) { return std::isfinite(v) && v > 0; }
bool finite_positive(const Window& w) {
  return std::isfinite(w.x) && std::isfinite(w.y) && finite_positive(w.width) && finite_positive(w.height);
}

constexpr std::pair<TargetChannel, const char*> kTargetChannelNames[] = {{TargetChannel::kBox, "box"},
                                                                          {TargetChannel::kMask, "mask"}};

}  // namespace

TargetChannel parse_target_channel(const std::string& name) {
  return parse_name(name, "target channel", kTargetChannelNames);
}

std::string to_string(TargetChannel channel) { return name_of(channel, kTargetChannelNames); }

ObservationRenderer::ObservationRenderer(vulkan::Context& ctx, const ObservationConfig& config,
                                         int capacity, int image_width, int image_height,
                                         const TargetMasks* targets)
    : ctx_(ctx),
      config_(checked(config, capacity, image_width, image_height, targets)),
      capacity_(capacity),
      image_width_(image_width),
      image_height_(image_height),
      state_bytes_(size_t(config.width) * config.height * kStateChannels),
      states_(make_states(ctx, config, capacity)),
      renderer_(ctx, renderer_options(ctx, config, capacity)),
      // The shader samples a 2D array, and a one-layer Image gets a plain 2D view: keep >= 2.
      observed_(ctx, vk::Format::eR8G8B8A8Unorm, uint32_t(image_width), uint32_t(image_height),
                vk::ImageUsageFlagBits::eSampled | vk::ImageUsageFlagBits::eTransferDst,
                fmt::format("observed images ({} of {}x{})", capacity, image_width, image_height),
                uint32_t(std::max(capacity, 2))),
      staging_(ctx, vk::DeviceSize(image_width) * image_height * 4,
               vk::BufferUsageFlagBits::eTransferSrc, vulkan::Buffer::Memory::kHostWrite,
               "observed image staging"),
      requests_(ctx, sizeof(ComposeRequestGpu) * renderer_.options().max_batch,
                vk::BufferUsageFlagBits::eStorageBuffer, vulkan::Buffer::Memory::kHostWrite,
                "state requests"),
      compose_(make_kernel(ctx, config_)),
      shading_(ctx, kShading),
      no_targets_(ctx, 16, vk::BufferUsageFlagBits::eStorageBuffer, vulkan::Buffer::Memory::kDevice,
                  "no target masks"),
      crops_(ctx, config.target_crops ? vk::DeviceSize(config.width) * config.height * capacity : 16,
             vk::BufferUsageFlagBits::eStorageBuffer, vulkan::Buffer::Memory::kHostRead,
             "target crops"),
      uses_targets_(config.target_channel == TargetChannel::kMask || config.target_crops),
      intrinsics_(capacity),
      uploaded_(capacity, false),
      timer_(ctx, {"render", "composition"}) {
  // Bilinear, black outside the image (the layer coordinate is not filtered or wrapped).
  sampler_ = vk::raii::Sampler(
      ctx.device(), vk::SamplerCreateInfo{.magFilter = vk::Filter::eLinear,
                                          .minFilter = vk::Filter::eLinear,
                                          .mipmapMode = vk::SamplerMipmapMode::eNearest,
                                          .addressModeU = vk::SamplerAddressMode::eClampToBorder,
                                          .addressModeV = vk::SamplerAddressMode::eClampToBorder,
                                          .maxLod = 0.0f,
                                          .borderColor = vk::BorderColor::eFloatTransparentBlack,
                                          .unnormalizedCoordinates = false});
  auto& d = compose_.descriptors();
  d.write_buffer(kRequests, requests_);
  d.write_buffer(kVisibility, renderer_.visibility());
  d.write_buffer(kHypotheses, renderer_.hypotheses());
  d.write_image(kObserved, observed_.view(), *sampler_, vk::ImageLayout::eShaderReadOnlyOptimal);
  d.write_buffer(kStates, states_);
  d.write_buffer(kTargets, uses_targets_ ? targets->buffer() : no_targets_);
  d.write_buffer(kTargetCrops, crops_);
  if (uses_targets_) target_width_ = targets->width(), target_height_ = targets->height();
  for (vulkan::Buffer* b : {&states_, &crops_}) {
    std::memset(b->mapped<uint8_t>().data(), 0, b->size());
    b->flush();
  }
  // The descriptor names every layer, so every layer is in the sampled layout from the start;
  // a layer is read only once an image has been uploaded into it.
  ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    vulkan::image_barrier(cmd, observed_, vk::ImageLayout::eUndefined,
                          vk::ImageLayout::eShaderReadOnlyOptimal, S::eNone, A::eNone,
                          S::eComputeShader, A::eShaderSampledRead);
  });
}

void ObservationRenderer::upload_image(int slot, std::span<const uint8_t> rgb, const Intrinsics& K) {
  if (slot < 0 || slot >= capacity_)
    throw std::invalid_argument(
        fmt::format("observation upload: slot {} is out of range (capacity {})", slot, capacity_));
  const size_t pixels = size_t(image_width_) * image_height_;
  if (rgb.size() != 3 * pixels)
    throw std::invalid_argument(fmt::format(
        "observation upload: image of {} bytes, expected {}x{} RGB ({} bytes)", rgb.size(),
        image_width_, image_height_, 3 * pixels));
  if (!(finite_positive(K.fx) && finite_positive(K.fy) && std::isfinite(K.cx) && std::isfinite(K.cy)))
    throw std::invalid_argument(
        "observation upload: intrinsics must be finite with positive focal lengths");
  uint8_t* rgba = staging_.mapped<uint8_t>().data();
  for (size_t p = 0; p < pixels; ++p) {
    std::memcpy(rgba + 4 * p, rgb.data() + 3 * p, 3);
    rgba[4 * p + 3] = 255;
  }
  staging_.flush();
  const uint32_t layer = uint32_t(slot);
  ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
    // The whole layer is replaced, so its old contents may be discarded (from UNDEFINED); the
    // barrier still orders the copy after earlier renders' reads.
    vulkan::image_barrier(cmd, observed_, vk::ImageLayout::eUndefined,
                          vk::ImageLayout::eTransferDstOptimal, S::eComputeShader,
                          A::eShaderSampledRead, S::eCopy, A::eTransferWrite, layer, 1);
    cmd.copyBufferToImage(
        staging_.handle(), observed_.handle(), vk::ImageLayout::eTransferDstOptimal,
        vk::BufferImageCopy{.imageSubresource = {.aspectMask = vk::ImageAspectFlagBits::eColor,
                                                 .mipLevel = 0, .baseArrayLayer = layer,
                                                 .layerCount = 1},
                            .imageExtent = {uint32_t(image_width_), uint32_t(image_height_), 1}});
    vulkan::image_barrier(cmd, observed_, vk::ImageLayout::eTransferDstOptimal,
                          vk::ImageLayout::eShaderReadOnlyOptimal, S::eCopy, A::eTransferWrite,
                          S::eComputeShader, A::eShaderSampledRead, layer, 1);
  });
  intrinsics_[slot] = K;
  uploaded_[slot] = true;
}

void ObservationRenderer::validate(std::span<const StateRequest> requests, const GpuMeshTable& meshes) const {
  std::vector<bool> seen(capacity_, false);
  for (size_t k = 0; k < requests.size(); ++k) {
    const StateRequest& r = requests[k];
    const std::string which = fmt::format("observation render: request {} (slot {})", k, r.slot);
    if (r.slot < 0 || r.slot >= capacity_)
      throw std::invalid_argument(
          fmt::format("{}: slot out of range (capacity {})", which, capacity_));
    if (!uploaded_[r.slot])
      throw std::invalid_argument(which + ": no image has been uploaded for this slot");
    if (seen[r.slot]) throw std::invalid_argument(which + ": repeated slot in one render");
    if (r.mesh < 0 || r.mesh >= int(meshes.size()))
      throw std::invalid_argument(fmt::format("{}: mesh {} is not in the table of {}", which, r.mesh, meshes.size()));
    seen[r.slot] = true;
    if (!is_valid_pose(r.pose))
      throw std::invalid_argument(which + ": invalid pose (non-finite values or R not a rotation)");
    if (!finite_positive(r.window))
      throw std::invalid_argument(which + ": window is not finite and positive");
    if (r.box.width < 0 || r.box.height < 0)
      throw std::invalid_argument(which + ": box of negative size");
    if (uses_targets_ && !finite_positive(r.frame))
      throw std::invalid_argument(which + ": target frame is not finite and positive");
  }
}

void ObservationRenderer::record_batch(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes,
                                       std::span<const StateRequest> batch) {
  std::vector<Hypothesis> hypotheses;
  hypotheses.reserve(batch.size());
  const auto gpu_requests = requests_.mapped<ComposeRequestGpu>();
  for (size_t n = 0; n < batch.size(); ++n) {
    const StateRequest& r = batch[n];
    hypotheses.push_back({.pose = r.pose,
                          .K = crop_intrinsics(intrinsics_[r.slot], r.window, config_.width, config_.height),
                          .mesh = r.mesh});
    gpu_requests[n] = {glm::vec4(r.window.x, r.window.y, r.window.width, r.window.height),
                       glm::ivec4(r.box.x, r.box.y, r.box.width, r.box.height),
                       glm::vec4(r.frame.x, r.frame.y, r.frame.width, r.frame.height),
                       glm::ivec4(r.slot, 0, 0, 0)};
  }
  requests_.flush();
  timer_.begin(cmd);
  renderer_.record(cmd, meshes, hypotheses);
  timer_.mark(cmd, kRenderPhase);
  shading_.bind(compose_.descriptors(), meshes);
  // The visibility buffer before the composer reads it, and the previous batch's state writes
  // before this batch's (the dispatch counts as writing the whole state buffer). The renderer's
  // own barriers happen to cover both today; this one keeps the composer correct without
  // relying on them.
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eComputeShader,
                         A::eShaderStorageRead | A::eShaderStorageWrite);
  // The rendered colour is shaded under the exporter's default light, as every state has been.
  const ExportLighting light;
  const ComposePush push{
      glm::ivec4(config_.width, config_.height, int(batch.size()), 0),
      glm::vec4(image_width_, image_height_, target_width_, target_height_),
      glm::vec4(light.ambient, light.diffuse, 0, 0), glm::vec4(light.to_light, 0)};
  compose_.dispatch(cmd, &push, shade_blocks(config_.width), shade_blocks(config_.height),
                    uint32_t(batch.size()), MeshShadingBindings::variant(meshes));
  timer_.mark(cmd, kCompositionPhase);
  vulkan::memory_barrier(cmd, S::eComputeShader, A::eShaderStorageWrite, S::eHost, A::eHostRead);
}

void ObservationRenderer::render(const GpuMeshTable& meshes, std::span<const StateRequest> requests) {
  const auto start = std::chrono::steady_clock::now();
  validate(requests, meshes);
  // One renderer record() per submission: a batch larger than the renderer's takes several.
  const size_t per_submission = size_t(renderer_.options().max_batch);
  for (size_t first = 0; first < requests.size(); first += per_submission) {
    const auto batch = requests.subspan(first, std::min(per_submission, requests.size() - first));
    ctx_.submit_and_wait(
        [&](const vk::raii::CommandBuffer& cmd) { record_batch(cmd, meshes, batch); });
    timer_.collect();
  }
  states_.invalidate();
  if (config_.target_crops) crops_.invalidate();
  last_render_seconds_ =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::span<const uint8_t> ObservationRenderer::states() const {
  return states_.mapped<const uint8_t>().first(state_bytes_ * capacity_);
}

std::span<const uint8_t> ObservationRenderer::state_of(int slot) const {
  if (slot < 0 || slot >= capacity_)
    throw std::out_of_range(
        fmt::format("observation: no slot {} (capacity {})", slot, capacity_));
  return states().subspan(size_t(slot) * state_bytes_, state_bytes_);
}

std::span<const uint8_t> ObservationRenderer::target_crops() const {
  if (!config_.target_crops) return {};
  return crops_.mapped<const uint8_t>().first(size_t(config_.width) * config_.height * capacity_);
}

vk::DeviceSize ObservationRenderer::memory_bytes() const {
  return states_.size() + crops_.size() + renderer_.memory_bytes() +
         observed_.memory_size() + staging_.size() + requests_.size() + no_targets_.size();
}

}  // namespace posefree
