// CPU reference rasteriser: the oracle the GPU renderer is tested against, and the CPU baseline
// of the render profiler. Same conventions as the Vulkan renderer:
//  - OpenCV camera (engine/geometry.h); pixel (i, j) is sampled at its centre (i + 0.5, j + 0.5)
//    in edge coordinates.
//  - Vertices snapped to 1/256 pixel (8 sub-pixel bits, as llvmpipe and most GPUs do), edge
//    functions evaluated exactly in 64-bit integers.
//  - Fill rule: top-left (a sample exactly on an edge is covered only if the edge is a top edge
//    or a left edge), so pixels on an edge shared by two triangles are drawn exactly once.
//  - Near plane: triangles are clipped in camera space at Z = near (mm); nothing behind it is
//    drawn. No far plane.
//  - Depth: reversed, d = near / Z, interpolated linearly in screen space (d is affine in screen
//    space); a pixel keeps the largest d (nearest surface). Reported depth is camera Z = near / d
//    in mm, 0 where the mask is empty.
//  - No face culling: both sides of every triangle are drawn.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "engine/geometry.h"
#include "engine/mask_stats.h"
#include "engine/mesh.h"

namespace posefree {

struct CpuRasterOptions {
  float near_mm = kDefaultNearMm;  // near clipping plane, camera Z in mm
  bool depth = true;               // also produce camera-Z depth images
  int threads = 0;                 // worker threads; 0 = hardware concurrency
};

// Images of a batch, each width * height, row-major, hypothesis-major.
struct CpuRasterOutput {
  int width = 0, height = 0, count = 0;
  std::vector<uint8_t> mask;  // count * width * height; 255 inside, 0 outside
  std::vector<float> depth;   // count * width * height camera Z in mm (0 = empty); empty if !depth

  std::span<const uint8_t> mask_of(int i) const {
    return {mask.data() + size_t(i) * width * height, size_t(width) * height};
  }
  std::span<const float> depth_of(int i) const {
    return {depth.data() + size_t(i) * width * height, size_t(width) * height};
  }
};

// Rasterises each hypothesis' mesh (meshes[hypothesis.mesh]) once per hypothesis, each with its
// own pose and intrinsics, into width x height images, in parallel over hypotheses: the reference
// for a batch drawn from a GPU mesh table (engine/gpu_mesh_table.h). Throws std::invalid_argument
// for an empty mesh list, a bad mesh, or a hypothesis naming no mesh of the list.
CpuRasterOutput cpu_rasterize(std::span<const Mesh> meshes, std::span<const Hypothesis> hypotheses,
                              int width, int height, const CpuRasterOptions& options = {});

// The same with one mesh (every hypothesis' mesh index must be 0).
CpuRasterOutput cpu_rasterize(const Mesh& mesh, std::span<const Hypothesis> hypotheses, int width,
                              int height, const CpuRasterOptions& options = {});

// Each hypothesis' MaskStats against its target (`targets`: masks of width x height bytes, one
// after another; hypothesis.target indexes them, -1 for none; no ignore regions), from a bit mask
// its silhouette's row spans are OR-ed into and popcounts: the reward's statistics without an
// image, as the fused silhouette pass computes them on the GPU (engine/silhouette_stats.h), here
// as the scalar floor that pass is measured against (posefree bench render --backends span).
// Coverage is cpu_rasterize's, exactly (options.depth is not read). Throws as cpu_rasterize
// does, and std::invalid_argument for targets that are not whole masks or a target index
// beyond them.
std::vector<MaskStats> cpu_silhouette_stats(std::span<const Mesh> meshes, std::span<const Hypothesis> hypotheses,
                                            std::span<const uint8_t> targets, int width, int height,
                                            const CpuRasterOptions& options = {});

}  // namespace posefree
