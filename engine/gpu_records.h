// Hypotheses into, and statistics out of, the device layouts of shaders/gpu_layouts.h: shared by
// every pass that reads a batch of hypotheses (BatchRenderer, SilhouetteStats) or writes
// MaskStatsGpu (MaskReducer, SilhouetteStats), so that they validate and convert alike.
#pragma once

#include <cstddef>

#include "engine/geometry.h"
#include "engine/gpu_mesh_table.h"
#include "engine/mask_stats.h"
#include "shaders/gpu_layouts.h"

namespace posefree {

// Throws std::invalid_argument naming hypothesis `index` when its pose is not a finite rigid
// transform (or beyond float range), its intrinsics are invalid, its target is below -1 or it
// names no mesh of `meshes`.
void check_hypothesis(const Hypothesis& h, const GpuMeshTable& meshes, size_t index);

// The device record of a hypothesis; `tile` is its origin in the pipeline rasteriser's atlas.
gpu::HypothesisGpu to_gpu(const Hypothesis& h, glm::ivec2 tile = glm::ivec2(0));

// MaskStats of a device reduction (an empty mask has no centroid and no box).
MaskStats from_gpu(const gpu::MaskStatsGpu& g);

}  // namespace posefree
