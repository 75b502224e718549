// Writes a synthetic dataset's folders, camera.json, models/ and scene JSON files
// (envs/bop_writer.h), each file whole or not at all.
#include "envs/bop_writer.h"

#include <array>
#include <fstream>
#include <iterator>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "engine/atomic_file.h"
#include "engine/geometry.h"
#include "envs/bop_dataset.h"

namespace posefree::synth_detail {
namespace {

namespace fs = std::filesystem;
// Insertion order keeps image ids in numeric order ("2" before "10"), as BOP's own files have it.
using json = nlohmann::ordered_json;

constexpr int kSceneId = 1;

// A file of the dataset, whole or not at all (an interrupted run leaves no half-written file).
void write_file(const fs::path& path, std::string_view bytes) {
  try {
    write_file_atomically(path, bytes);
  } catch (const AtomicWriteError& e) {
    throw std::runtime_error(std::string("synth: ") + e.what());
  }
}

void write_json(const fs::path& path, const json& j) { write_file(path, j.dump(1) + "\n"); }

// BOP writes [-1, -1, -1, -1] for the box of an empty silhouette.
json bbox_json(const std::optional<BoundingBox>& b) {
  if (!b) return {-1, -1, -1, -1};
  return {b->x, b->y, b->width, b->height};
}

}  // namespace

fs::path scene_dir(const SynthConfig& c) {
  return c.out / "train" / fmt::format("{:06d}", kSceneId);
}

void prepare_output(const SynthConfig& c) {
  fs::remove(c.out / "camera.json");
  fs::remove_all(c.out / "models");
  fs::remove_all(c.out / "train");
  fs::create_directories(c.out / "models");
  for (const char* folder : {"rgb", "depth", "mask", "mask_visib"}) fs::create_directories(scene_dir(c) / folder);
}

std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (!in) throw std::runtime_error("synth: cannot read '" + path.string() + "'");
  return bytes;
}

void write_models(const SynthConfig& c, const std::vector<SynthObject>& objects,
                  const std::vector<Mesh>& meshes, const std::vector<std::string>& plys) {
  json info;
  for (size_t i = 0; i < objects.size(); ++i) {
    write_file(c.out / "models" / bop_model_file_name(objects[i].obj_id), plys[i]);
    const Bounds b = mesh_bounds(meshes[i]);
    info[std::to_string(objects[i].obj_id)] = {
        {"diameter", mesh_diameter(meshes[i])}, {"min_x", b.min.x},
        {"min_y", b.min.y},                     {"min_z", b.min.z},
        {"size_x", double(b.max.x) - b.min.x},  {"size_y", double(b.max.y) - b.min.y},
        {"size_z", double(b.max.z) - b.min.z}};
  }
  write_json(c.out / "models" / "models_info.json", info);
  write_json(c.out / "camera.json", {{"cx", c.K.cx}, {"cy", c.K.cy}, {"depth_scale", kSynthDepthScale},
                                      {"fx", c.K.fx}, {"fy", c.K.fy}, {"height", c.height},
                                      {"width", c.width}});
}

void write_scene_files(const SynthConfig& c, const std::vector<SynthAnnotation>& annotations) {
  const std::array<double, 9> K{c.K.fx, 0, c.K.cx, 0, c.K.fy, c.K.cy, 0, 0, 1};
  json gt, camera, info;
  for (const SynthAnnotation& a : annotations) {  // in image, then scene_gt order
    const std::string id = std::to_string(a.im_id);
    gt[id].push_back({{"cam_R_m2c", rotation_to_bop(a.pose.R)},
                      {"cam_t_m2c", {a.pose.t.x, a.pose.t.y, a.pose.t.z}},
                      {"obj_id", a.obj_id}});
    camera[id] = {{"cam_K", K}, {"depth_scale", kSynthDepthScale}};
    info[id].push_back({{"bbox_obj", bbox_json(a.bbox_obj)},
                        {"bbox_visib", bbox_json(a.bbox_visib)},
                        {"px_count_all", a.px_count_all},
                        {"px_count_visib", a.px_count_visib},
                        {"visib_fract", a.visib_fract}});
  }
  const fs::path dir = scene_dir(c);
  write_json(dir / "scene_gt.json", gt);
  write_json(dir / "scene_camera.json", camera);
  write_json(dir / "scene_gt_info.json", info);
}

}  // namespace posefree::synth_detail
