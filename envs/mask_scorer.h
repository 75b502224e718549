// Scores pose hypotheses against each episode's target mask in that episode's *reward frame*: a
// window of the full image fixed when the target is set (centred on the target's box, `scale`
// times its extent, the zoom's 4/3 aspect) and rendered at a fixed raster size. The frame does
// not follow the state's zoom window, so the IoU of a pose is the same whatever crop the policy
// sees, and a pose scores the same at every step of an episode.
//
// Everything stays on the device: hypotheses are rendered straight into the frame (crop
// intrinsics), reduced against the target set, and only MaskStats (48 bytes each) come back.
// Scoring takes the fused silhouette pass (engine/silhouette_stats.h) where the frame fits it,
// and the general rasteriser + reduction for the rare hypothesis whose triangles need clipping
// (and for frames too large for the fused pass); the numbers are the same either way.
// Centroids and boxes are returned in full-image pixels, so the centring reward's distances are
// in the camera image's pixels whatever the frame's resolution.
#pragma once

#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "engine/batch_renderer.h"
#include "engine/mask_reducer.h"
#include "engine/mask_stats.h"
#include "engine/mesh.h"
#include "engine/silhouette_stats.h"
#include "engine/target_masks.h"
#include "engine/vk/gpu_timer.h"

namespace posefree {

struct ScorerConfig {
  int width = 160;     // reward-frame raster (pixels)
  int height = 120;
  double scale = 2.0;  // frame size = scale x the target box's extent (larger side, 4/3 aspect)
  int max_batch = 0;   // hypotheses per submission; 0: as many as the device holds, up to 1024
  bool fused = true;   // score through the fused silhouette pass where the frame fits it; false:
                       // always the general rasteriser + reduction (the same numbers; to compare)
};

// A full-image mask given by the caller (a BOP mask_visib file, a segmentation): row-major bytes,
// nonzero = object.
struct MaskView {
  std::span<const uint8_t> pixels;
  int width = 0, height = 0;
};

// The target of one episode slot: rendered from a pose (masks from ground truth) or given.
struct TargetRequest {
  int slot = 0;
  int mesh = 0;              // the slot's object: its entry in the scorer's mesh table
  Intrinsics K;              // of the full image
  std::optional<Pose> pose;  // render the target at this pose ...
  MaskView mask;             // ... or use this mask (when pose is empty)
  // With a given mask: where the object may be hidden by something else (e.g. the other
  // detections of its image), of the mask's size, or empty for nowhere. Rendered pixels there
  // count in no union (engine/target_masks.h), so a pose is not pushed to shrink into the
  // visible part of an occluded object.
  MaskView ignore;
  // What the target is, for messages (e.g. "scene 1 image 2 object 5 (its mask file)");
  // empty: "slot N".
  std::string name;
};

// The reward frame of a slot and its target's statistics.
struct TargetFrame {
  int mesh = 0;                // mesh table entry the slot's hypotheses (and a rendered target) draw
  Window window;               // the frame in the full image (edge coordinates)
  Intrinsics K_full;           // camera of the full image
  Intrinsics K_frame;          // crop_intrinsics(K_full, window, width, height)
  uint32_t area = 0;           // target pixels in the frame
  glm::dvec2 centroid{0.0};    // target centroid, full-image pixels (OpenCV)
  BoundingBox box;             // target box, full-image pixels (BOP convention)
};

struct ScoreRequest {
  int slot = 0;  // whose target the pose is scored against, and so which mesh draws it
  Pose pose;
};

struct FrameScore {
  MaskStats stats;       // areas in frame pixels; centroid and bbox in full-image pixels
  bool clipped = false;  // the rendered mask touches the frame's border: part of it may lie
                         // outside, so union is undercounted and stats.iou() is an upper bound
};

class MaskScorer {
 public:
  // `capacity` slots over the meshes of `meshes` (one Bounds per entry: they place the first,
  // coarse frame of a rendered target). Each slot's hypotheses draw the mesh its target names,
  // and a batch of any mix goes to the device as one submission.
  MaskScorer(vulkan::Context& ctx, const GpuMeshTable& meshes, std::vector<Bounds> bounds,
             const ScorerConfig& config, int capacity);

  // Sets the targets of the given slots. Throws std::invalid_argument for a bad slot or mesh
  // index, an invalid pose, a mask of the wrong size, and for a target that is empty (object out of view, empty
  // segmentation), naming the slot.
  void set_targets(std::span<const TargetRequest> requests);
  const TargetFrame& target(int slot) const;
  // Every slot's target mask in its reward frame (target(slot).window), slot by slot.
  const TargetMasks& target_masks() const { return targets_; }

  // Stats of every hypothesis against its slot's target, in request order; as many submissions
  // as the batch needs. Throws std::invalid_argument for a slot with no target or an invalid pose.
  std::vector<FrameScore> score(std::span<const ScoreRequest> requests);

  const ScorerConfig& config() const { return config_; }
  int capacity() const { return capacity_; }
  int max_batch() const { return renderer_.options().max_batch; }
  // Device time spent rasterising and reducing since construction (GPU timestamps); the fused
  // pass, which does both, counts as rasterising.
  double render_seconds() const { return timer_.seconds(kRender); }
  double reduce_seconds() const { return timer_.seconds(kReduce); }
  vk::DeviceSize memory_bytes() const;

 private:
  enum Phase { kRender, kReduce };
  void check_slot(int slot) const;
  void set_rendered_targets(std::span<const TargetRequest> requests);
  void set_given_target(const TargetRequest& request);
  FrameScore to_full_image(const MaskStats& frame_stats, const TargetFrame& frame) const;
  // Renders and reduces `hyps` (at most max_batch) in one submission; with store_first_slot >= 0
  // the masks also become the targets of slots store_first_slot + i.
  std::vector<MaskStats> run(std::span<const Hypothesis> hyps, int store_first_slot = -1);
  // The same through the fused silhouette pass where it can (no store).
  std::vector<MaskStats> run_fused(std::span<const Hypothesis> hyps);

  vulkan::Context& ctx_;
  const GpuMeshTable& meshes_;
  std::vector<Bounds> bounds_;  // per mesh table entry
  ScorerConfig config_;
  int capacity_;
  BatchRenderer renderer_;
  TargetMasks targets_;
  MaskReducer reducer_;
  std::unique_ptr<SilhouetteStats> silhouettes_;  // null when the frame is too large for it
  vulkan::GpuTimer timer_;
  std::vector<std::optional<TargetFrame>> frames_;
};

// The window of the reward frame around `box` (full-image pixels): centred on it, height =
// scale x max(box height, box width / aspect), width = height x aspect (aspect: envs/zoom.h's
// kZoomAspect), at least 8 px high.
Window frame_around(const BoundingBox& box, double scale);

}  // namespace posefree
