// BOP19's Visible Surface Discrepancy (VSD), as bop_toolkit defines it (bop_toolkit_lib/
// pose_error.py `vsd` with the step cost, visibility.py's "bop19" mode, misc.py's distance
// images): the estimate's and the ground truth's depth, rendered by the engine at the test
// image's camera, compared on their visible parts, visibility decided against the test image's
// depth map. docs/method.md ("Metrics") states it.
#pragma once

#include <array>
#include <span>
#include <vector>

#include "engine/geometry.h"
#include "engine/batch_renderer.h"
#include "engine/gpu_mesh_table.h"
#include "engine/image_export.h"
#include "engine/vk/context.h"
#include "envs/bop_dataset.h"

namespace posefree {

// BOP19's parameters (scripts/eval_bop19_pose.py): delta 15 mm for every dataset but ITODD (5);
// tau 0.05, 0.10, ..., 0.50 of the object's diameter, and the same ten values as the
// correctness thresholds on the error.
inline constexpr double kVsdDeltaMm = 15.0;
inline constexpr int kVsdTaus = 10;
inline double bop19_vsd_tau(int k) { return 0.05 + k * 0.05; }  // x diameter; also threshold k

// A depth image: camera Z in mm per pixel, row-major, 0 where there is none.
struct DepthView {
  std::span<const float> mm;
  int width = 0, height = 0;
};

// VSD errors of an estimate at the ten taus (tau_k = bop19_vsd_tau(k) x diameter_mm), in [0, 1]:
// `estimate` and `truth` are the object's rendered depth in the two poses, `test` the test
// image's depth map, all of one size and camera K. Pixels are compared as distances from the
// camera centre (depth x |((u - cx) / fx, (v - cy) / fy, 1)|, u and v integer pixel
// coordinates). Visible: ground truth where it is rendered and (its distance - the test's) <=
// delta or the test has no depth; estimate where that holds for it, or where it is rendered
// and the ground truth is visible. Error = (pixels of the union whose distances differ by at
// least tau, counting every pixel outside the intersection) / union; 1 for an empty union.
// Throws std::invalid_argument for images of different sizes.
std::array<double, kVsdTaus> vsd_errors(DepthView test, DepthView estimate, DepthView truth, const Intrinsics& K,
                                        double diameter_mm, double delta_mm = kVsdDeltaMm);

// One VSD evaluation: an object's estimate and ground truth in one image.
struct VsdCase {
  int mesh = 0;          // entry of the mesh table
  Pose estimate, truth;  // object-to-camera, mm
  double diameter_mm = 0;
};

// Renders both poses of each case at an image's camera on the GPU, a few cases per submission,
// and computes their errors against the image's depth map. One renderer for every image of its
// size, so that a dataset's images share the device buffers.
class VsdRenderer {
 public:
  VsdRenderer(vulkan::Context& ctx, int width, int height);
  int width() const { return width_; }
  int height() const { return height_; }

  // The errors of `cases` in `image` (this renderer's size) against its depth map (its file,
  // scaled by depth_scale). Throws std::invalid_argument when the image has no depth map or
  // another size, ImageError for a depth map that cannot be read or is not the image's size.
  std::vector<std::array<double, kVsdTaus>> errors(const GpuMeshTable& meshes, const BopImage& image,
                                                   std::span<const VsdCase> cases);

 private:
  vulkan::Context& ctx_;
  int width_, height_, cases_per_batch_;
  BatchRenderer renderer_;
  ImageExporter exporter_;
};

}  // namespace posefree
