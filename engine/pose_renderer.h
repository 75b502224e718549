// Renders and scores pose hypotheses of one mesh at one raster size, the whole image, against one
// target (a mask or a pose): the engine's pieces put together for callers that want images and
// statistics of many poses of one camera, in as few submissions as the device allows. What
// `posefree render` and the Python Renderer (python/) do.
//
//   PoseRenderer r(ctx, load_mesh(path), {.width = 640, .height = 480, .lod = "auto"});
//   r.set_target_mask(mask);  // or r.set_target_pose(pose, K)
//   r.render(poses, K, {.mask = false}, [&](int first, const ImageBatchView& images,
//                                          std::span<const MaskStats> stats) { ... });
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "engine/batch_renderer.h"
#include "engine/image_export.h"
#include "engine/lod_fidelity.h"
#include "engine/mask_reducer.h"
#include "engine/mask_stats.h"
#include "engine/target_masks.h"

namespace posefree {

struct PoseRendererOptions {
  int width = 640;
  int height = 480;
  std::string lod = "none";  // the hypotheses' mesh (make_lod): "none", "auto" or a triangle count
  int max_batch = 256;       // hypotheses per submission, at most; fewer where the device holds fewer
  Rasterizer rasterizer = Rasterizer::kCompute;
};

class PoseRenderer {
 public:
  // Throws std::invalid_argument for a bad size, LOD setting or max_batch, and for a size too
  // large for one hypothesis on this device.
  PoseRenderer(vulkan::Context& ctx, Mesh mesh, const PoseRendererOptions& options);
  ~PoseRenderer();

  int width() const { return options_.width; }
  int height() const { return options_.height; }
  int batch() const { return batch_; }  // hypotheses per submission
  const Mesh& mesh() const { return full_; }
  const LodChoice& lod() const { return lod_; }

  // The target the hypotheses are scored against: a width x height mask (row-major bytes,
  // nonzero = object), or the mesh rendered at a pose (always the full mesh: the real
  // silhouette), whose mask is returned. Throws std::invalid_argument for a mask of another size,
  // an empty mask, or an invalid pose.
  void set_target_mask(std::span<const uint8_t> mask);
  std::vector<uint8_t> set_target_pose(const Pose& pose, const Intrinsics& K);
  void clear_target();
  bool has_target() const { return has_target_; }

  // Renders `poses` (all seen by K) batch by batch; after each batch's submission calls
  // each(first, images, stats): the images `what` selects of poses first, first + 1, ... (views
  // valid during the call), and with a target their statistics (empty without). Throws
  // std::invalid_argument naming the pose for an invalid one, before anything is rendered.
  using BatchCallback = std::function<void(int first, const ImageBatchView& images, std::span<const MaskStats> stats)>;
  void render(std::span<const Pose> poses, const Intrinsics& K, const ExportSelection& what,
              const BatchCallback& each);

 private:
  ImageExporter* exporter_for(const ExportSelection& what);

  vulkan::Context& ctx_;
  PoseRendererOptions options_;
  Mesh full_;
  LodChoice lod_;
  GpuMeshTable gpu_full_, gpu_lod_;
  int batch_ = 0;
  BatchRenderer renderer_;
  TargetMasks targets_;
  MaskReducer reducer_;
  bool has_target_ = false;
  // One exporter per channel selection asked for (at most 7), made on first use.
  std::vector<std::pair<int, std::unique_ptr<ImageExporter>>> exporters_;
};

}  // namespace posefree
