// Pose sets for tests, benchmarks and LOD measurements: the object centred in a raster and seen
// from many directions, as a zoomed state crop sees it.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "engine/geometry.h"
#include "engine/mesh.h"

namespace posefree {

// A rotation drawn uniformly from SO(3) (normalised Gaussian quaternion).
glm::dmat3 random_rotation(std::mt19937& rng);

// `views` hypotheses spread over the view sphere (Fibonacci directions, varied in-plane angle)
// with the object centred and its diameter spanning `fill` of a resolution x resolution raster.
std::vector<Hypothesis> standard_views(const Mesh& mesh, int resolution, int views = 64,
                                       double fill = 0.8);

// `count` uniformly random rotations, the object spanning about `fill` of a width x height
// raster, its centre jittered around the raster's centre (sd 5% of the larger side).
std::vector<Hypothesis> random_views(const Mesh& mesh, int count, int width, int height,
                                     double fill, uint32_t seed);

}  // namespace posefree
