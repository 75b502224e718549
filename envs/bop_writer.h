// Writer of a synthetic dataset's BOP files other than the images (envs/synth.h gives the
// layout): the folders, camera.json, models/ with models_info.json, and the scene's JSON files.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "engine/mesh.h"
#include "envs/synth.h"

namespace posefree::synth_detail {

// The depth maps' unit (scene_camera.json's depth_scale): 0.1 mm, so 16 bits reach 6.5 m.
inline constexpr double kSynthDepthScale = 0.1;

// The folder of the dataset's one scene, train/000001, which holds the images and masks.
std::filesystem::path scene_dir(const SynthConfig& c);

// Empties what an earlier run wrote (only that, so a mistaken --out loses nothing else) and
// creates the folders.
void prepare_output(const SynthConfig& c);

// The whole mesh file, read before prepare_output in case it lives in the models/ it empties.
std::string read_bytes(const std::filesystem::path& path);

// Every object's mesh file (`plys`, read beforehand) and models_info.json entry, and camera.json.
void write_models(const SynthConfig& c, const std::vector<SynthObject>& objects,
                  const std::vector<Mesh>& meshes, const std::vector<std::string>& plys);

// The scene's scene_gt.json, scene_camera.json and scene_gt_info.json, of `annotations` in
// image, then scene_gt order.
void write_scene_files(const SynthConfig& c, const std::vector<SynthAnnotation>& annotations);

}  // namespace posefree::synth_detail
