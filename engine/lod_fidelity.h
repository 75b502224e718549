// How well a simplified mesh keeps the silhouette: IoU of its masks against the full mesh's masks
// at the same poses, measured on the GPU (full-mesh masks become the targets).
#pragma once

#include <span>
#include <string>
#include <vector>

#include "engine/geometry.h"
#include "engine/mesh.h"
#include "engine/vk/context.h"

namespace posefree {

struct LodFidelity {
  double mean_iou = 0;  // the fidelity figure reported beside LOD rows
  double min_iou = 0;
  int views = 0;
};

// Mean and worst mask IoU of `lod` against `full` over `hypotheses` (rendered at width x height).
LodFidelity measure_lod_fidelity(vulkan::Context& ctx, const Mesh& full, const Mesh& lod,
                                 std::span<const Hypothesis> hypotheses, int width, int height);

struct LodChoice {
  Mesh mesh;
  LodFidelity fidelity;
};

// The coarsest LOD for a resolution x resolution raster whose mean fidelity over the standard
// views reaches `min_fidelity`: starts at lod_triangle_budget(resolution) and doubles the budget
// until it does (or the full mesh is reached, fidelity 1).
LodChoice choose_lod(vulkan::Context& ctx, const Mesh& full, int resolution,
                     double min_fidelity = 0.99);


// The mesh to draw masks with, from a user's LOD setting: "none" (the full mesh), "auto"
// (choose_lod for `resolution`) or a triangle count. Throws std::invalid_argument for anything else.
LodChoice make_lod(vulkan::Context& ctx, const Mesh& full, const std::string& spec, int resolution);

}  // namespace posefree
