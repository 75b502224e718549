// The state of PFRL's MDP (docs/environment.md), made on the GPU for a whole batch of
// episodes: 8 channels at the network's input size, zoomed through each episode's window
// (envs/zoom.h). The rendered channels come from rendering the mesh directly at the crop's
// intrinsics (crop_intrinsics), so nothing full-size is rendered or resampled; the observed
// channels are sampled from the episode's image, which stays on the device for the episode.
//
// One render() = per batch of at most the renderer's max batch: rasterise, then compose the
// states (the rendered mask and colour resolved from the visibility buffer and shaded as
// ImageExporter shades them, in the same pass), in one submission; the states stay in
// host-visible device memory for the trainer to wrap without copying.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "engine/batch_renderer.h"
#include "engine/image_export.h"  // ExportLighting
#include "engine/mesh_shading.h"
#include "engine/mask_stats.h"
#include "engine/target_masks.h"
#include "engine/vk/gpu_timer.h"

namespace posefree {

// observed RGB (0-2), target (3: box or mask), rendered RGB (4-6), rendered mask (7)
inline constexpr int kStateChannels = 8;

// What channel 3 shows of the target.
enum class TargetChannel {
  kBox,   // its 2D box, filled (the paper's state)
  kMask,  // the target mask itself: a policy then compares silhouettes directly, and needs a
          // mask at test time (a segmentation), not only a box
};
TargetChannel parse_target_channel(const std::string& name);  // "box" | "mask"
std::string to_string(TargetChannel channel);

struct ObservationConfig {
  int width = 128;   // state size in pixels (envs/zoom.h's kZoomAspect)
  int height = 96;
  TargetChannel target_channel = TargetChannel::kBox;
  // TargetChannel::kBox: each state pixel shows the fraction of its footprint inside the box
  // (0-255), so that the box's edges keep their sub-pixel position in the state as the mask
  // channel's do; false: the paper's fill, 255 where the pixel's sample point is inside, which
  // moves each edge by up to half a state pixel: for the ape at 64x48, up to 3-4% of its scale
  // (3-4 cm of depth at a metre; docs/environment.md).
  bool box_coverage = false;
  // Also write each request's target-mask crop (target_crops()): the mask channel's values
  // whatever channel 3 shows, e.g. the label of an auxiliary loss beside the box state. Needs
  // the target masks, like TargetChannel::kMask.
  bool target_crops = false;
  // Requests per submission; 0: as many as the device allows (BatchRenderer::max_batch_for),
  // at most the capacity. Smaller values save device memory for a large capacity.
  int max_batch = 0;
};

// What the state of one episode is made from, this step.
struct StateRequest {
  int slot = 0;    // episode slot: which uploaded image, and which row of the output batch
  int mesh = 0;    // the episode's object: its entry in the mesh table rendered
  Pose pose;       // current pose (object-to-camera, mm)
  Window window;   // zoom window in the full image, edge coordinates (engine/geometry.h)
  BoundingBox box; // box drawn into the box channel, full-image pixels ([x, x + w) convention)
  Window frame;    // TargetChannel::kMask: the reward frame that the slot's target mask fills
};

// Every channel is uint8. State pixel (i, j) stands for the full-image edge point
//   x = window.x + (i + 0.5) * window.width / W,  y = window.y + (j + 0.5) * window.height / H:
//  - 0-2: the observed image sampled bilinearly there (source pixel k centred at k + 0.5),
//    black outside the image;
//  - 3, TargetChannel::kBox: 255 where that point lies in [box.x, box.x + box.width) x
//    [box.y, box.y + box.height); with box_coverage, 255 x the area fraction of the pixel's
//    footprint [window.x + i * window.width / W, window.x + (i + 1) * window.width / W] x
//    (the same in y) inside that box, rounded;
//    TargetChannel::kMask: the slot's target mask (slot `slot` of the TargetMasks, covering
//    `frame`) sampled bilinearly there as 0-255 (frame pixel k centred at k + 0.5, 0 outside);
//  - 4-6, 7: ImageExporter's colour (default ExportLighting) and mask of
//    Hypothesis{pose, crop_intrinsics(K, window, W, H)}, byte for byte.
class ObservationRenderer {
 public:
  // `capacity` episode slots; every uploaded observed image is image_width x image_height RGB.
  // `targets` (TargetChannel::kMask or target_crops only, at least `capacity` slots; it must
  // outlive this)
  // holds each slot's target mask, e.g. MaskScorer::target_masks().
  // Throws std::invalid_argument (sizes not positive, kMask or target_crops without targets or
  // with too few) or
  // vulkan::VulkanError (too large for the device, with the capacity and state size in the
  // message).
  ObservationRenderer(vulkan::Context& ctx, const ObservationConfig& config, int capacity,
                      int image_width, int image_height, const TargetMasks* targets = nullptr);
  // Its descriptors refer to its renderer's buffers: not copyable or movable.
  ObservationRenderer(const ObservationRenderer&) = delete;
  ObservationRenderer& operator=(const ObservationRenderer&) = delete;

  // Once per episode: the observed image (image_width * image_height * 3 bytes, RGB,
  // row-major) and its camera intrinsics, for slot `slot`. Throws std::invalid_argument (bad
  // slot, wrong size, invalid intrinsics).
  void upload_image(int slot, std::span<const uint8_t> rgb, const Intrinsics& K);

  // Renders the states of `requests` (any subset of slots, each at most once) into rows `slot`
  // of the output, in as many submissions as the max batch needs; other rows keep what they
  // held. Throws std::invalid_argument, before anything is rendered, for a slot out of range or
  // without an uploaded image, a repeated slot, an invalid pose (is_valid_pose), a window that
  // is not finite and positive, a box of negative size, or (kMask, target_crops) a frame that is
  // not finite and positive.
  void render(const GpuMeshTable& meshes, std::span<const StateRequest> requests);

  // The whole batch: [capacity][height][width][kStateChannels] bytes (NHWC), in host-visible
  // device memory, valid until the next render(). Rows never rendered are zero.
  std::span<const uint8_t> states() const;
  // One row of states(); throws std::out_of_range for a bad slot.
  std::span<const uint8_t> state_of(int slot) const;
  // With config.target_crops: [capacity][height][width] bytes, the target mask sampled at every
  // state pixel exactly as channel 3 of TargetChannel::kMask shows it; rows as states(). Empty
  // without.
  std::span<const uint8_t> target_crops() const;

  const ObservationConfig& config() const { return config_; }
  int capacity() const { return capacity_; }
  int max_batch() const { return renderer_.options().max_batch; }  // requests per submission
  vk::DeviceSize memory_bytes() const;
  double last_render_seconds() const { return last_render_seconds_; }  // all submissions of it
  // Device time since construction (GPU timestamps) of the state's render (visibility buffer)
  // and of its composition (observed RGB, target channel, shading), so that a benchmark can say
  // which of the two a state costs.
  double render_device_seconds() const { return timer_.seconds(kRenderPhase); }
  double composition_device_seconds() const { return timer_.seconds(kCompositionPhase); }

 private:
  void validate(std::span<const StateRequest> requests, const GpuMeshTable& meshes) const;
  void record_batch(const vk::raii::CommandBuffer& cmd, const GpuMeshTable& meshes,
                    std::span<const StateRequest> batch);

  vulkan::Context& ctx_;
  ObservationConfig config_;
  int capacity_ = 0;
  int image_width_ = 0, image_height_ = 0;
  size_t state_bytes_ = 0;  // one row of states()
  vulkan::Buffer states_;   // first, so that an oversized capacity fails before anything else
  BatchRenderer renderer_;
  vulkan::Image observed_;  // RGBA8, one layer per slot
  vulkan::Buffer staging_;  // one observed image, reused by every upload
  vulkan::Buffer requests_;
  vulkan::ComputeKernel compose_;
  MeshShadingBindings shading_;
  vulkan::Buffer no_targets_;  // bound in place of the target masks (box channel, no crops)
  vulkan::Buffer crops_;       // config.target_crops; else 16 bytes that are bound, never written
  bool uses_targets_ = false;  // kMask or target_crops
  int target_width_ = 0, target_height_ = 0;
  vk::raii::Sampler sampler_{nullptr};
  std::vector<Intrinsics> intrinsics_;  // per slot
  std::vector<bool> uploaded_;          // per slot
  double last_render_seconds_ = 0;
  static constexpr int kRenderPhase = 0, kCompositionPhase = 1;
  vulkan::GpuTimer timer_;
};

}  // namespace posefree
