// The checks of a synth config, all done before anything is written, and the lists it names:
// the objects the scenes draw from and the rotations their poses start from.
#pragma once

#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "engine/geometry.h"
#include "envs/synth.h"

namespace posefree::synth_detail {

// Throws std::invalid_argument("synth: " + problem): a bad config, camera file, models folder
// or rotations dataset.
[[noreturn]] void bad_config(const std::string& problem);

// The raster each pose is rendered into a second time to see its whole silhouette: the image
// padded by half its size on every side, at the image's pixel scale. The padding is whole
// pixels, so its samples are those of the image shifted by (x, y).
struct PaddedRaster {
  int x = 0, y = 0;           // padding left and above (pixels)
  int width = 0, height = 0;  // raster size
  Intrinsics K;
};

PaddedRaster padded_raster(const SynthConfig& c);

// The config as the generator uses it: camera.json's image size and intrinsics in place of its
// own, when it names one, and its background folders replaced by their image files (throws,
// naming the path, for one that is missing or a folder without images).
SynthConfig resolved(SynthConfig c);

// Throws (bad_config) unless every number of the config is in its range.
void check_numbers(const SynthConfig& c);
// Throws (bad_config) unless the output folder may be written: missing, empty, or overwrite.
void check_output(const SynthConfig& c);

// The list the scenes draw from: a models folder's, the given meshes, or the one mesh; every
// id valid and once, every mesh a PLY file.
std::vector<SynthObject> scene_objects(const SynthConfig& c);

// Per object of the list, the rotations its poses start from: its ground truth in c.rotations
// (each made an exact rotation), or none for uniform rotations.
std::vector<std::vector<glm::dmat3>> source_rotations(const SynthConfig& c,
                                                      const std::vector<SynthObject>& objects);

}  // namespace posefree::synth_detail
