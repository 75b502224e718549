// The checks of a synth config and the object and rotation lists it names (envs/synth_config.h).
#include "envs/synth_config.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>
#include <string>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>

#include "engine/text.h"
#include "envs/bop_dataset.h"

namespace posefree::synth_detail {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::ordered_json;  // the type the writer uses (envs/bop_writer.cpp)

// Bounds that keep a mistyped number from asking for hours of work or gigabytes of buffers.
constexpr int kMaxPerImage = 100;
constexpr int kMaxOccluders = 100;

bool finite_positive(double x) { return std::isfinite(x) && x > 0; }

}  // namespace

[[noreturn]] void bad_config(const std::string& problem) {
  throw std::invalid_argument("synth: " + problem);
}

PaddedRaster padded_raster(const SynthConfig& c) {
  PaddedRaster p{c.width / 2, c.height / 2, c.width + 2 * (c.width / 2),
                 c.height + 2 * (c.height / 2), {}};
  p.K = crop_intrinsics(c.K, Window{-double(p.x), -double(p.y), double(p.width), double(p.height)},
                        p.width, p.height);
  return p;
}

namespace {

// The camera file's image size and intrinsics, in place of c's.
void read_camera(SynthConfig& c) {
  const std::string name = "camera file '" + c.camera.string() + "'";
  std::ifstream in(c.camera, std::ios::binary);
  if (!in) bad_config(name + (fs::exists(c.camera) ? " cannot be read" : " not found"));
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    bad_config(name + " is not valid JSON (" + e.what() + ")");
  }
  const auto number = [&](const char* key, bool size) {
    const bool ok = j.is_object() && j.contains(key) &&
                    (size ? j[key].is_number_integer() : j[key].is_number());
    if (!ok)
      bad_config(fmt::format("{} has no {} \"{}\" (a BOP camera.json gives width, height, fx, fy, "
                             "cx, cy)", name, size ? "integer" : "number", key));
    const double value = j[key].get<double>();
    if (size && !(value >= 1 && value <= 100000))
      bad_config(fmt::format("{}: \"{}\" must be a positive image size, got {}", name, key, value));
    return value;
  };
  c.width = int(number("width", true));
  c.height = int(number("height", true));
  c.K = {number("fx", false), number("fy", false), number("cx", false), number("cy", false)};
}

bool is_image_file(const fs::path& path) {
  const std::string ext = lower_extension(path);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg";
}

// Background folders replaced by their image files, in name order.
std::vector<fs::path> background_files(const std::vector<fs::path>& given) {
  std::vector<fs::path> files;
  for (const fs::path& path : given) {
    if (fs::is_regular_file(path)) {
      if (!is_image_file(path)) bad_config("background image '" + path.string() + "' is not a PNG or JPEG file");
      files.push_back(path);
    } else if (fs::is_directory(path)) {
      std::vector<fs::path> inside;
      for (const auto& entry : fs::directory_iterator(path))
        if (entry.is_regular_file() && is_image_file(entry.path())) inside.push_back(entry.path());
      if (inside.empty()) bad_config("background folder '" + path.string() + "' holds no PNG or JPEG image");
      std::sort(inside.begin(), inside.end());
      files.insert(files.end(), inside.begin(), inside.end());
    } else {
      bad_config("background image '" + path.string() + "' not found");
    }
  }
  return files;
}

}  // namespace

SynthConfig resolved(SynthConfig c) {
  if (!c.camera.empty()) read_camera(c);
  c.backgrounds = background_files(c.backgrounds);
  return c;
}

void check_numbers(const SynthConfig& c) {
  if (c.images < 1 || c.images > 1000000)
    bad_config(fmt::format("images must be in 1..1000000 (BOP's 6-digit ids), got {}", c.images));
  if (c.width < 1 || c.height < 1)
    bad_config(fmt::format("image size must be positive, got {}x{}", c.width, c.height));
  // The padded raster goes through the 32-bit mask reductions (engine/batch_renderer.h).
  const PaddedRaster p = padded_raster(c);
  if (double(p.width) * p.height * std::max(p.width, p.height) >= 4294967296.0)
    bad_config(fmt::format("{}x{} is too large: the whole silhouettes are measured in a {}x{} "
                           "raster, beyond the 32-bit mask reductions (images up to about 800x800)",
                           c.width, c.height, p.width, p.height));
  if (!finite_positive(c.K.fx) || !finite_positive(c.K.fy) || !std::isfinite(c.K.cx) ||
      !std::isfinite(c.K.cy))
    bad_config("K must have finite fx, fy > 0 and finite cx, cy");
  if (!finite_positive(c.min_distance_mm) || !std::isfinite(c.max_distance_mm) ||
      c.max_distance_mm < c.min_distance_mm)
    bad_config(fmt::format("distances must satisfy 0 < min <= max, got {}..{} mm",
                           c.min_distance_mm, c.max_distance_mm));
  if (!(c.centre_margin >= 0 && c.centre_margin <= 1))
    bad_config(fmt::format("centre_margin must be in [0, 1], got {}", c.centre_margin));
  if (c.noise_amplitude < 0 || c.noise_amplitude > 64)
    bad_config(fmt::format("noise_amplitude must be in 0..64 levels, got {}", c.noise_amplitude));
  if (c.batch < 1) bad_config(fmt::format("batch must be positive, got {}", c.batch));
  if (c.per_image < 1 || c.per_image > kMaxPerImage)
    bad_config(fmt::format("per_image must be in 1..{}, got {}", kMaxPerImage, c.per_image));
  if (!(c.max_overlap >= 0 && c.max_overlap <= 1))
    bad_config(fmt::format("max_overlap must be in [0, 1], got {}", c.max_overlap));
  if (!(c.rotation_spread_deg >= 0 && c.rotation_spread_deg <= 180))
    bad_config(fmt::format("rotation_spread_deg must be in [0, 180], got {}", c.rotation_spread_deg));
  if (c.occluders < 0 || c.occluders > kMaxOccluders)
    bad_config(fmt::format("occluders must be in 0..{}, got {}", kMaxOccluders, c.occluders));
}

void check_output(const SynthConfig& c) {
  if (c.out.empty()) bad_config("no output folder given");
  if (fs::exists(c.out) && !fs::is_directory(c.out))
    bad_config("output '" + c.out.string() + "' exists and is not a folder");
  if (fs::is_directory(c.out) && !fs::is_empty(c.out) && !c.overwrite)
    bad_config("output folder '" + c.out.string() +
               "' is not empty: choose a new one, or allow overwriting (--overwrite) to replace "
               "its camera.json, models/ and train/");
}

// ---- the objects ----

namespace {

void check_mesh_file(const fs::path& mesh) {
  if (!fs::is_regular_file(mesh)) bad_config("mesh file '" + mesh.string() + "' not found");
  // models/ must hold a PLY; converting other formats is not implemented.
  if (lower_extension(mesh) != ".ply")
    bad_config("mesh '" + mesh.string() +
               "' is not a .ply: only PLY meshes are copied into models/ for now; convert it");
}

// The ids models_info.json lists, in numeric order.
std::vector<int> models_info_ids(const fs::path& models) {
  const fs::path path = models / "models_info.json";
  if (!fs::is_directory(models)) bad_config("models folder '" + models.string() + "' not found");
  if (!fs::is_regular_file(path))
    bad_config("models folder '" + models.string() +
               "' has no models_info.json: a BOP models folder lists its objects there");
  std::ifstream in(path, std::ios::binary);
  json info;
  try {
    info = json::parse(in);
  } catch (const json::exception& e) {
    bad_config("'" + path.string() + "' is not valid JSON (" + e.what() + ")");
  }
  if (!info.is_object()) bad_config("'" + path.string() + "' is not a JSON object keyed by object id");
  std::vector<int> ids;
  for (const auto& [key, value] : info.items()) {
    int id = 0;
    const auto [end, error] = std::from_chars(key.data(), key.data() + key.size(), id);
    if (error != std::errc() || end != key.data() + key.size())
      bad_config(fmt::format("'{}': key \"{}\" is not an object id", path.string(), key));
    ids.push_back(id);
  }
  std::sort(ids.begin(), ids.end());
  return ids;
}

// The objects of c.models: those of c.objects, in that order, or all that have a mesh.
std::vector<SynthObject> models_folder_objects(const SynthConfig& c) {
  const std::vector<int> listed = models_info_ids(c.models);
  const auto object = [&](int id) { return SynthObject{c.models / bop_model_file_name(id), id}; };
  std::vector<SynthObject> out;
  if (c.objects.empty()) {
    for (const int id : listed)
      if (fs::is_regular_file(object(id).mesh)) out.push_back(object(id));
    if (out.empty())
      bad_config(fmt::format("models folder '{}' has no mesh of the objects its models_info.json "
                             "lists ({})", c.models.string(), fmt::join(listed, ", ")));
    return out;
  }
  for (const int id : c.objects) {
    if (std::find(listed.begin(), listed.end(), id) == listed.end())
      bad_config(fmt::format("object {} is not in '{}' (its models_info.json lists objects {})", id,
                             c.models.string(), fmt::join(listed, ", ")));
    out.push_back(object(id));
  }
  return out;
}

}  // namespace

std::vector<SynthObject> scene_objects(const SynthConfig& c) {
  if (!c.models.empty() && !c.meshes.empty())
    bad_config("give either a models folder or a list of meshes, not both");
  if (!c.objects.empty() && c.models.empty())
    bad_config("objects picks ids of a models folder: give the models folder too");
  const std::vector<SynthObject> list = !c.models.empty()   ? models_folder_objects(c)
                                        : !c.meshes.empty() ? c.meshes
                                                            : std::vector{SynthObject{c.mesh, c.obj_id}};
  std::set<int> ids;
  for (const SynthObject& o : list) {
    if (o.obj_id < 1 || o.obj_id > 999999)
      bad_config(fmt::format("obj_id must be in 1..999999, got {}", o.obj_id));
    if (!ids.insert(o.obj_id).second) bad_config(fmt::format("object {} is listed twice", o.obj_id));
    check_mesh_file(o.mesh);
  }
  return list;
}

std::vector<std::vector<glm::dmat3>> source_rotations(const SynthConfig& c,
                                                      const std::vector<SynthObject>& objects) {
  std::vector<std::vector<glm::dmat3>> out(objects.size());
  if (c.rotations.empty()) return out;
  BopDataset dataset;
  try {
    dataset = BopDataset::open({.root = c.rotations, .split = c.rotations_split});
  } catch (const BopError& e) {
    bad_config(std::string("rotations dataset: ") + e.what());
  }
  std::map<int, std::vector<glm::dmat3>> by_object;
  for (const BopAnnotation* a : dataset.annotations())
    by_object[a->obj_id].push_back(nearest_rotation(a->pose.R));
  for (size_t i = 0; i < objects.size(); ++i) {
    const auto it = by_object.find(objects[i].obj_id);
    if (it == by_object.end()) {
      std::vector<int> ids;  // (not std::views::keys: clang 14, the fuzz build's, rejects it with libstdc++ 12)
      for (const auto& [known, _] : by_object) ids.push_back(known);
      bad_config(fmt::format("the rotations dataset '{}' (split {}) has no ground truth of object {} "
                             "(it has poses of objects {} with a mesh)", c.rotations.string(),
                             c.rotations_split, objects[i].obj_id, fmt::join(ids, ", ")));
    }
    out[i] = it->second;
  }
  return out;
}

}  // namespace posefree::synth_detail
