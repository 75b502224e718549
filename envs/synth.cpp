#include "envs/synth.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <set>
#include <span>
#include <stdexcept>
#include <string>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>

#include "engine/atomic_file.h"
#include "engine/batch_renderer.h"
#include "engine/image_export.h"
#include "engine/mask_reducer.h"
#include "engine/mesh.h"
#include "engine/views.h"
#include "envs/bop_dataset.h"

namespace posefree {
namespace {

// The depth maps' unit (scene_camera.json's depth_scale): 0.1 mm, so 16 bits reach 6.5 m.
constexpr double kSynthDepthScale = 0.1;

namespace fs = std::filesystem;
// Insertion order keeps image ids in numeric order ("2" before "10"), as BOP's own files have it.
using json = nlohmann::ordered_json;

constexpr int kSceneId = 1;
// Draws per image before giving up on fitting the object into the padded raster; with sane
// settings nearly every draw fits, so running out means the settings cannot work.
constexpr int kMaxPoseDraws = 1000;
// Separate each image's background (and noise), occluder and light streams from the pose
// stream of the same seed and from each other.
constexpr uint32_t kBackgroundStream = 0x62676e64;
constexpr uint32_t kOccluderStream = 0x6f63636c;
constexpr uint32_t kLightStream = 0x6c676874;
// Bounds that keep a mistyped number from asking for hours of work or gigabytes of buffers.
constexpr int kMaxPerImage = 100;
constexpr int kMaxOccluders = 100;

[[noreturn]] void bad_config(const std::string& problem) {
  throw std::invalid_argument("synth: " + problem);
}

bool finite_positive(double x) { return std::isfinite(x) && x > 0; }

// The raster each pose is rendered into a second time to see its whole silhouette: the image
// padded by half its size on every side, at the image's pixel scale. The padding is whole
// pixels, so its samples are those of the image shifted by (x, y).
struct PaddedRaster {
  int x = 0, y = 0;           // padding left and above (pixels)
  int width = 0, height = 0;  // raster size
  Intrinsics K;
};

PaddedRaster padded_raster(const SynthConfig& c) {
  PaddedRaster p{c.width / 2, c.height / 2, c.width + 2 * (c.width / 2),
                 c.height + 2 * (c.height / 2), {}};
  p.K = crop_intrinsics(c.K, Window{-double(p.x), -double(p.y), double(p.width), double(p.height)},
                        p.width, p.height);
  return p;
}

// The config with camera.json's image size and intrinsics in place of its own, when it names one.
SynthConfig with_camera(SynthConfig c) {
  if (c.camera.empty()) return c;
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

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char ch) { return std::tolower(ch); });
  return s;
}

void check_mesh_file(const fs::path& mesh) {
  if (!fs::is_regular_file(mesh)) bad_config("mesh file '" + mesh.string() + "' not found");
  // models/ must hold a PLY; converting other formats is not implemented.
  if (lower(mesh.extension().string()) != ".ply")
    bad_config("mesh '" + mesh.string() +
               "' is not a .ply: only PLY meshes are copied into models/ for now; convert it");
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

std::string model_file_name(int obj_id) { return fmt::format("obj_{:06d}.ply", obj_id); }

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
  const auto object = [&](int id) { return SynthObject{c.models / model_file_name(id), id}; };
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

// The list the scenes draw from: a models folder's, the given meshes, or the one mesh; every
// id valid and once, every mesh a PLY file.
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

// Per object of the list, the rotations its poses start from: its ground truth in c.rotations
// (each made an exact rotation), or none for uniform rotations.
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

// What the pose draw needs of a model: its box centre, size and corners, and its vertices for
// the projected box (object frame).
struct ModelShape {
  int obj_id = 0;
  glm::dvec3 centre{0.0};
  double radius = 0;  // half the diameter: the object's size for the margin
  std::array<glm::dvec3, 8> corners;
  std::span<const glm::vec3> vertices;  // the mesh's, which outlives the shape
};

ModelShape model_shape(const Mesh& mesh, int obj_id) {
  const Bounds b = mesh_bounds(mesh);
  ModelShape m{obj_id, (glm::dvec3(b.min) + glm::dvec3(b.max)) * 0.5, mesh_diameter(mesh) / 2, {},
               mesh.positions};
  for (int i = 0; i < 8; ++i)
    m.corners[i] = {i & 1 ? b.max.x : b.min.x, i & 2 ? b.max.y : b.min.y, i & 4 ? b.max.z : b.min.z};
  return m;
}

// The margin must leave room for the centre even at the nearest distance, where the object is
// largest; otherwise no draw could ever succeed.
void check_margin(const SynthConfig& c, const ModelShape& m) {
  const double mx = c.centre_margin * c.K.fx * m.radius / c.min_distance_mm;
  const double my = c.centre_margin * c.K.fy * m.radius / c.min_distance_mm;
  if (2 * mx >= c.width || 2 * my >= c.height)
    bad_config(fmt::format("at {} mm object {} (diameter {:.1f} mm) is too large for a {}x{} image "
                           "with centre_margin {}: increase the minimum distance",
                           c.min_distance_mm, m.obj_id, 2 * m.radius, c.width, c.height,
                           c.centre_margin));
}

// True when the model's box, hence the mesh, lies in front of the near plane and inside the
// padded raster: the projection of the box is the hull of its projected corners.
bool fits(const Pose& pose, const ModelShape& m, const PaddedRaster& p) {
  for (const glm::dvec3& corner : m.corners) {
    const glm::dvec3 q = pose.R * corner + pose.t;
    if (!(q.z > kDefaultNearMm)) return false;
    const glm::dvec2 uv = project(p.K, q) + 0.5;  // edge coordinates
    if (uv.x <= 0 || uv.y <= 0 || uv.x >= p.width || uv.y >= p.height) return false;
  }
  return true;
}

// `R` turned about a uniformly random axis by an angle ~ N(0, spread_deg).
glm::dmat3 perturbed(const glm::dmat3& R, double spread_deg, std::mt19937& rng) {
  std::normal_distribution<double> n;
  const glm::dvec3 axis = glm::normalize(glm::dvec3(n(rng), n(rng), n(rng)));
  const double angle = n(rng) * spread_deg * std::numbers::pi / 180;
  return glm::dmat3(glm::rotate(glm::dmat4(1.0), angle, axis)) * R;
}

// One draw as the header describes; the caller checks that it fits. `rotations` empty: uniform.
Pose draw_pose(std::mt19937& rng, const SynthConfig& c, const ModelShape& m,
               std::span<const glm::dmat3> rotations) {
  using U = std::uniform_real_distribution<double>;
  Pose pose;
  if (rotations.empty()) {
    pose.R = random_rotation(rng);
  } else {
    const size_t pick = std::uniform_int_distribution<size_t>(0, rotations.size() - 1)(rng);
    pose.R = perturbed(rotations[pick], c.rotation_spread_deg, rng);
  }
  const double z = U(c.min_distance_mm, c.max_distance_mm)(rng);
  const double mx = c.centre_margin * c.K.fx * m.radius / z;
  const double my = c.centre_margin * c.K.fy * m.radius / z;
  // Edge coordinates [mx, W - mx] are OpenCV coordinates [mx - 0.5, W - mx - 0.5].
  const double u = U(mx - 0.5, c.width - mx - 0.5)(rng);
  const double v = U(my - 0.5, c.height - my - 0.5)(rng);
  const glm::dvec3 centre_cam((u - c.K.cx) * z / c.K.fx, (v - c.K.cy) * z / c.K.fy, z);
  pose.t = centre_cam - pose.R * m.centre;
  return pose;
}

// The box of an instance's projected vertices (pixels): its silhouette's box, up to rasterisation.
struct Box {
  glm::dvec2 min{std::numeric_limits<double>::infinity()};
  glm::dvec2 max{-std::numeric_limits<double>::infinity()};
  double area() const { return std::max(0.0, max.x - min.x) * std::max(0.0, max.y - min.y); }
};

Box projected_box(const Pose& pose, const ModelShape& m, const Intrinsics& K) {
  Box box;
  for (const glm::vec3& vertex : m.vertices) {
    const glm::dvec2 uv = project(K, pose.R * glm::dvec3(vertex) + pose.t);
    box.min = glm::min(box.min, uv);
    box.max = glm::max(box.max, uv);
  }
  return box;
}

// Their intersection as a fraction of the smaller box (1 when one of them is degenerate).
double overlap(const Box& a, const Box& b) {
  const Box both{glm::max(a.min, b.min), glm::min(a.max, b.max)};
  const double smaller = std::min(a.area(), b.area());
  return smaller > 0 ? both.area() / smaller : 1.0;
}

// One object instance of an image: its object (index into the object list) and pose.
struct Instance {
  int object = 0;
  Pose pose;
};
using Scene = std::vector<Instance>;

// The objects image i shows (indices into the list of n): k distinct ones drawn uniformly, or
// the whole list in order when it is no longer than k, which draws nothing from the stream (so
// a one-object dataset is what it was before scenes had several objects).
std::vector<int> choose_objects(int n, int k, std::mt19937& rng) {
  std::vector<int> all(size_t(n), 0);
  std::iota(all.begin(), all.end(), 0);
  if (n <= k) return all;
  for (int i = 0; i < k; ++i) std::swap(all[i], all[std::uniform_int_distribution<int>(i, n - 1)(rng)]);
  all.resize(size_t(k));
  return all;
}

[[noreturn]] void no_pose_fits(const SynthConfig& c, int im_id, const ModelShape& m, int overlapping) {
  const std::string outside = "behind the near plane or more than half an image beyond the border";
  if (overlapping == 0)
    throw std::runtime_error(fmt::format(
        "synth: image {}: {} pose draws put part of object {} (diameter {:.1f} mm) {}: increase the "
        "distances", im_id, kMaxPoseDraws, m.obj_id, 2 * m.radius, outside));
  throw std::runtime_error(fmt::format(
      "synth: image {}: {} pose draws found no place for object {} (diameter {:.1f} mm): {} "
      "overlapped an instance placed before by more than max_overlap {} of the smaller box, the "
      "others put part of it {}: lower per_image, or raise max_overlap, the distances or the image "
      "size", im_id, kMaxPoseDraws, m.obj_id, 2 * m.radius, overlapping, c.max_overlap, outside));
}

// Every image's instances, image by image from one stream, so that the dataset does not depend
// on the batch size. Each instance is drawn until it fits and, among several, until its box
// overlaps none of those placed before it by more than max_overlap.
std::vector<Scene> draw_scenes(const SynthConfig& c, const std::vector<ModelShape>& shapes,
                               const std::vector<std::vector<glm::dmat3>>& rotations,
                               const PaddedRaster& p) {
  std::mt19937 rng(c.seed);
  const int k = std::min(c.per_image, int(shapes.size()));
  std::vector<Scene> scenes;
  for (int i = 0; i < c.images; ++i) {
    Scene scene;
    std::vector<Box> boxes;
    for (const int object : choose_objects(int(shapes.size()), k, rng)) {
      const ModelShape& m = shapes[object];
      for (int draw = 0, overlapping = 0;; ++draw) {
        if (draw == kMaxPoseDraws) no_pose_fits(c, i, m, overlapping);
        const Pose pose = draw_pose(rng, c, m, rotations[object]);
        if (!fits(pose, m, p)) continue;
        if (k > 1) {
          const Box box = projected_box(pose, m, c.K);
          if (std::any_of(boxes.begin(), boxes.end(),
                          [&](const Box& b) { return overlap(box, b) > c.max_overlap; })) {
            ++overlapping;
            continue;
          }
          boxes.push_back(box);
        }
        scene.push_back({object, pose});
        break;
      }
    }
    scenes.push_back(std::move(scene));
  }
  return scenes;
}

// One image's random light (see the header): its own stream, so that it changes nothing else.
struct ImageLight {
  ExportLighting shading;
  glm::dvec3 gain{1.0};  // per-channel factor on the objects' colour
};

ImageLight draw_light(const SynthConfig& c, int im_id) {
  using U = std::uniform_real_distribution<double>;
  std::seed_seq seeds{c.seed, uint32_t(im_id), kLightStream};
  std::mt19937 rng(seeds);
  // Uniform over the cap of directions within 60 deg of the view direction (+z): the light
  // shines from around the camera, so the direction towards it is within 60 deg of -z.
  const double cos_theta = U(0.5, 1.0)(rng), phi = U(0.0, 2 * std::numbers::pi)(rng);
  const double sin_theta = std::sqrt(1 - cos_theta * cos_theta);
  ImageLight light;
  light.shading.to_light = glm::vec3(sin_theta * std::cos(phi), sin_theta * std::sin(phi), -cos_theta);
  light.shading.ambient = float(U(0.2, 0.5)(rng));
  light.shading.diffuse = float(U(0.6, 1.2)(rng));
  for (int ch = 0; ch < 3; ++ch) light.gain[ch] = U(0.85, 1.15)(rng);
  return light;
}

// A file of the dataset, whole or not at all (an interrupted run leaves no half-written file).
void write_file(const fs::path& path, std::string_view bytes) {
  try {
    write_file_atomically(path, bytes);
  } catch (const AtomicWriteError& e) {
    throw std::runtime_error(std::string("synth: ") + e.what());
  }
}

void write_json(const fs::path& path, const json& j) { write_file(path, j.dump(1) + "\n"); }

fs::path scene_dir(const SynthConfig& c) {
  return c.out / "train" / fmt::format("{:06d}", kSceneId);
}

// Empties what an earlier run wrote (only that, so a mistaken --out loses nothing else) and
// creates the folders.
void prepare_output(const SynthConfig& c) {
  fs::remove(c.out / "camera.json");
  fs::remove_all(c.out / "models");
  fs::remove_all(c.out / "train");
  fs::create_directories(c.out / "models");
  for (const char* folder : {"rgb", "depth", "mask", "mask_visib"}) fs::create_directories(scene_dir(c) / folder);
}

// The whole mesh file, read before prepare_output in case it lives in the models/ it empties.
std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (!in) throw std::runtime_error("synth: cannot read '" + path.string() + "'");
  return bytes;
}

// Every object's mesh file (`plys`, read beforehand) and models_info.json entry, and camera.json.
void write_models(const SynthConfig& c, const std::vector<SynthObject>& objects,
                  const std::vector<Mesh>& meshes, const std::vector<std::string>& plys) {
  json info;
  for (size_t i = 0; i < objects.size(); ++i) {
    write_file(c.out / "models" / model_file_name(objects[i].obj_id), plys[i]);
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

// BOP writes [-1, -1, -1, -1] for the box of an empty silhouette.
json bbox_json(const std::optional<BoundingBox>& b) {
  if (!b) return {-1, -1, -1, -1};
  return {b->x, b->y, b->width, b->height};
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

// ---- backgrounds ----

glm::vec3 random_colour(std::mt19937& rng) {
  std::uniform_real_distribution<float> level(0.0f, 255.0f);
  return {level(rng), level(rng), level(rng)};
}

// Low-frequency base: four random corner colours blended bilinearly.
void paint_gradient(std::vector<glm::vec3>& px, int w, int h, std::mt19937& rng) {
  const glm::vec3 c00 = random_colour(rng), c10 = random_colour(rng), c01 = random_colour(rng),
                  c11 = random_colour(rng);
  for (int y = 0; y < h; ++y) {
    const float fy = h > 1 ? float(y) / float(h - 1) : 0.5f;
    for (int x = 0; x < w; ++x) {
      const float fx = w > 1 ? float(x) / float(w - 1) : 0.5f;
      px[size_t(y) * w + x] = glm::mix(glm::mix(c00, c10, fx), glm::mix(c01, c11, fx), fy);
    }
  }
}

// One ellipse blended over `px`. Sizes are log-uniform from 1% to 35% of the image's smaller
// side, so that small ones clutter at the scale of the object's parts. A third carry stripes
// 3-30 px apart, as fine as the object's shading detail; the others a smooth colour ramp. Half
// have hard edges and half soft ones (up to 4 px), so neither edge kind singles out the object.
void paint_ellipse(std::vector<glm::vec3>& px, int w, int h, std::mt19937& rng) {
  using U = std::uniform_real_distribution<float>;
  const float side = float(std::min(w, h));
  const auto size = [&] { return side * std::exp(U(std::log(0.01f), std::log(0.35f))(rng)); };
  const glm::vec2 centre(U(-0.1f, 1.1f)(rng) * w, U(-0.1f, 1.1f)(rng) * h);
  const float a = std::max(1.0f, size()), b = std::max(1.0f, size());
  const float angle = U(0.0f, std::numbers::pi_v<float>)(rng);
  const glm::vec3 c0 = random_colour(rng), c1 = random_colour(rng);
  const float softness = U(0.0f, 1.0f)(rng) < 0.5f ? 0.0f : U(0.5f, 4.0f)(rng);  // pixels
  const bool stripes = U(0.0f, 1.0f)(rng) < 1.0f / 3.0f;
  const float wavenumber = 2.0f * std::numbers::pi_v<float> / U(3.0f, 30.0f)(rng);
  const float phase = U(0.0f, 2.0f * std::numbers::pi_v<float>)(rng);
  const float ca = std::cos(angle), sa = std::sin(angle), thin = std::min(a, b);
  // (1 - d) * thin approximates the distance inside the edge in pixels, d the elliptic radius;
  // a soft edge reaches half its softness beyond the ellipse.
  const float reach = std::max(a, b) * (1.0f + softness / thin) + 1.0f;
  const int x0 = std::max(0, int(centre.x - reach)), x1 = std::min(w - 1, int(centre.x + reach));
  const int y0 = std::max(0, int(centre.y - reach)), y1 = std::min(h - 1, int(centre.y + reach));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const float dx = float(x) - centre.x, dy = float(y) - centre.y;
      const float along = ca * dx + sa * dy, ex = along / a, ey = (ca * dy - sa * dx) / b;
      const float d = std::sqrt(ex * ex + ey * ey);
      const float alpha = softness == 0.0f ? float(d < 1.0f)
                                           : std::clamp((1.0f - d) * thin / softness + 0.5f, 0.0f, 1.0f);
      if (alpha <= 0.0f) continue;
      const float t = stripes ? 0.5f + 0.5f * std::sin(wavenumber * along + phase)
                              : std::clamp(0.5f + 0.5f * ex, 0.0f, 1.0f);
      glm::vec3& p = px[size_t(y) * w + x];
      p = glm::mix(p, glm::mix(c0, c1, t), alpha);
    }
}

// ---- composition ----

// What one instance's renders give: its mask, depth (camera Z in mm, 0 outside it) and
// colour in the image, and its whole silhouette's statistics (the padded render).
struct InstanceRender {
  std::span<const uint8_t> mask;
  std::span<const float> depth;
  std::span<const uint8_t> colour;
  MaskStats whole;
};

// Per pixel, 1 + the instance whose surface is nearest there, 0 where there is none (ties go to
// the earlier instance).
std::vector<uint8_t> nearest_instances(std::span<const InstanceRender> instances, size_t pixels) {
  std::vector<uint8_t> owner(pixels, 0);
  std::vector<float> nearest(instances.size() > 1 ? pixels : 0, std::numeric_limits<float>::infinity());
  for (size_t j = 0; j < instances.size(); ++j)
    for (size_t p = 0; p < pixels; ++p)
      if (instances[j].mask[p] && (nearest.empty() || instances[j].depth[p] < nearest[p])) {
        owner[p] = uint8_t(j + 1);
        if (!nearest.empty()) nearest[p] = instances[j].depth[p];
      }
  return owner;
}

// Each instance's shaded colour where it is the nearest, times the light's gain when there is one.
void composite(Image8& rgb, std::span<const uint8_t> owner, std::span<const InstanceRender> instances,
               const ImageLight* light) {
  for (size_t p = 0; p < owner.size(); ++p) {
    if (!owner[p]) continue;
    const uint8_t* colour = &instances[owner[p] - 1].colour[3 * p];
    for (int ch = 0; ch < 3; ++ch)
      rgb.pixels[3 * p + ch] =
          light ? uint8_t(std::clamp(std::lround(colour[ch] * light->gain[ch]), 0l, 255l)) : colour[ch];
  }
}

// An occluder's outline (pixel coordinates) around `centre`, its size 5-25% of `side` across:
// an ellipse (as a 48-gon) or a star-shaped polygon of 3-8 corners, half each, at a random turn.
std::vector<glm::dvec2> occluder_outline(glm::dvec2 centre, double side, std::mt19937& rng) {
  using U = std::uniform_real_distribution<double>;
  const double radius = 0.5 * side * U(0.05, 0.25)(rng), turn = U(0.0, 2 * std::numbers::pi)(rng);
  std::vector<glm::dvec2> outline;  // around the origin, unturned
  if (U(0.0, 1.0)(rng) < 0.5) {
    const double minor = U(0.4, 1.0)(rng);
    for (int i = 0; i < 48; ++i) {
      const double t = 2 * std::numbers::pi * i / 48;
      outline.push_back(radius * glm::dvec2(std::cos(t), minor * std::sin(t)));
    }
  } else {
    std::vector<double> angles(size_t(std::uniform_int_distribution<int>(3, 8)(rng)));
    for (double& a : angles) a = U(0.0, 2 * std::numbers::pi)(rng);
    std::sort(angles.begin(), angles.end());
    for (const double a : angles)
      outline.push_back(radius * U(0.5, 1.0)(rng) * glm::dvec2(std::cos(a), std::sin(a)));
  }
  const double ca = std::cos(turn), sa = std::sin(turn);
  for (glm::dvec2& q : outline) q = centre + glm::dvec2(ca * q.x - sa * q.y, sa * q.x + ca * q.y);
  return outline;
}

// Even-odd rule: whether point q lies inside the closed outline.
bool inside(std::span<const glm::dvec2> outline, glm::dvec2 q) {
  bool in = false;
  for (size_t i = 0, j = outline.size() - 1; i < outline.size(); j = i++) {
    const glm::dvec2 a = outline[i], b = outline[j];
    if ((a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) * (b.x - a.x) / (b.y - a.y)) in = !in;
  }
  return in;
}

// Where an occluder goes: with probability 1/2 on a random visible pixel of a random visible
// instance, else anywhere in the image.
glm::dvec2 occluder_centre(std::span<const uint8_t> owner, int width, int height, std::mt19937& rng) {
  using U = std::uniform_real_distribution<double>;
  if (U(0.0, 1.0)(rng) < 0.5) {
    std::vector<size_t> visible_pixels(256, 0);
    for (const uint8_t o : owner) ++visible_pixels[o];
    std::vector<int> visible;
    for (int j = 1; j < 256; ++j)
      if (visible_pixels[j]) visible.push_back(j);
    if (!visible.empty()) {
      const int j = visible[std::uniform_int_distribution<size_t>(0, visible.size() - 1)(rng)];
      size_t k = std::uniform_int_distribution<size_t>(0, visible_pixels[j] - 1)(rng);
      for (size_t p = 0; p < owner.size(); ++p)
        if (owner[p] == j && k-- == 0) return {double(p % width), double(p / width)};
    }
  }
  return {U(-0.5, width - 0.5)(rng), U(-0.5, height - 0.5)(rng)};
}

// Paints `count` flat-coloured occluders over `rgb` (pixel centres inside the outline) and
// clears `owner` under them, so that the masks see what they hide.
void paint_occluders(Image8& rgb, std::vector<uint8_t>& owner, int count, std::mt19937& rng) {
  const int w = rgb.width, h = rgb.height;
  for (int i = 0; i < count; ++i) {
    const glm::dvec2 centre = occluder_centre(owner, w, h, rng);
    const std::vector<glm::dvec2> outline = occluder_outline(centre, std::min(w, h), rng);
    const glm::vec3 colour = random_colour(rng);
    Box box;
    for (const glm::dvec2& q : outline) box = {glm::min(box.min, q), glm::max(box.max, q)};
    const int x0 = std::max(0, int(std::floor(box.min.x))), x1 = std::min(w - 1, int(std::ceil(box.max.x)));
    const int y0 = std::max(0, int(std::floor(box.min.y))), y1 = std::min(h - 1, int(std::ceil(box.max.y)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        if (!inside(outline, {double(x), double(y)})) continue;
        const size_t p = size_t(y) * w + x;
        owner[p] = 0;
        for (int ch = 0; ch < 3; ++ch) rgb.pixels[3 * p + ch] = uint8_t(std::lround(colour[ch]));
      }
  }
}

// Sensor-like noise over everything, so that a noise-free region does not mark the object.
void add_noise(Image8& rgb, int amplitude, std::mt19937& rng) {
  if (amplitude == 0) return;
  std::uniform_int_distribution<int> noise(-amplitude, amplitude);
  for (uint8_t& v : rgb.pixels) v = uint8_t(std::clamp(int(v) + noise(rng), 0, 255));
}

// ---- rendering ----

// Both renders of a batch of scenes in one submission, every instance its own hypothesis,
// scene after scene: the image (mask, depth and colour exported) and the padded raster (only its statistics read back).
class SynthRenderer {
 public:
  SynthRenderer(vulkan::Context& ctx, const SynthConfig& c, const PaddedRaster& p, int hypotheses)
      : ctx_(ctx),
        c_(c),
        p_(p),
        image_(ctx, {.width = c.width, .height = c.height, .max_batch = hypotheses}),
        padded_(ctx, {.width = p.width, .height = p.height, .max_batch = hypotheses}),
        exporter_(ctx, image_, {.mask = true, .depth = true, .color = true}),
        whole_(ctx, padded_, nullptr) {}

  // Each scene's colour under its light of `lights`, or all under the headlight when it is empty.
  void render(const GpuMeshTable& meshes, std::span<const Scene> scenes,
              std::span<const ImageLight> lights) {
    std::vector<Hypothesis> in_image, in_padded;
    for (const Scene& scene : scenes)
      for (const Instance& instance : scene) {
        in_image.push_back({instance.pose, c_.K, -1, instance.object});
        in_padded.push_back({instance.pose, p_.K, -1, instance.object});
      }
    ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      image_.record(cmd, meshes, in_image);
      if (lights.empty()) {
        exporter_.record(cmd);
      } else {
        for (size_t i = 0, first = 0; i < scenes.size(); first += scenes[i++].size())
          exporter_.record_range(cmd, int(first), int(scenes[i].size()), lights[i].shading);
      }
      padded_.record(cmd, meshes, in_padded);
      whole_.record(cmd);
    });
  }
  ImageBatchView images() const { return exporter_.images(); }
  std::vector<MaskStats> whole() const { return whole_.results(); }

 private:
  vulkan::Context& ctx_;
  const SynthConfig& c_;
  const PaddedRaster& p_;
  BatchRenderer image_, padded_;
  ImageExporter exporter_;
  MaskReducer whole_;
};

// Images per submission: as many as asked and as the device holds at the padded size (the
// larger one), all of each image's instances together.
int batch_size(const vulkan::Context& ctx, const SynthConfig& c, const PaddedRaster& p, int per_image) {
  const int fit = BatchRenderer::max_batch_for(ctx, p.width, p.height);
  if (fit < per_image)
    throw std::runtime_error(fmt::format(
        "synth: this device cannot hold {} {}x{} rasters (the padded renders of one {}x{} image's "
        "instances): use smaller images or fewer instances per image", per_image, p.width, p.height,
        c.width, c.height));
  return std::min({c.batch, c.images, fit / per_image});
}

// The renders of the `count` instances from hypothesis `first` of the batch (one image's).
std::vector<InstanceRender> instance_renders(const ImageBatchView& images,
                                             const std::vector<MaskStats>& whole, int first,
                                             size_t count) {
  std::vector<InstanceRender> out;
  for (int h = first; h < first + int(count); ++h)
    out.push_back({images.mask_of(h), images.depth_of(h), images.color_of(h), whole[h]});
  return out;
}

// An image as seen: its colours, and per pixel 1 + the instance seen there (0: background or
// an occluder). `light` is null for the headlight.
struct Composite {
  Image8 rgb;
  std::vector<uint8_t> owner;
};

Composite compose(const SynthConfig& c, int im_id, std::span<const InstanceRender> instances,
                  const ImageLight* light) {
  std::seed_seq seeds{c.seed, uint32_t(im_id), kBackgroundStream};
  std::mt19937 rng(seeds);
  Composite out{random_background(c.width, c.height, rng),
                nearest_instances(instances, size_t(c.width) * c.height)};
  composite(out.rgb, out.owner, instances, light);
  if (c.occluders > 0) {
    std::seed_seq occluder_seeds{c.seed, uint32_t(im_id), kOccluderStream};
    std::mt19937 occluder_rng(occluder_seeds);
    paint_occluders(out.rgb, out.owner, c.occluders, occluder_rng);
  }
  add_noise(out.rgb, c.noise_amplitude, rng);
  return out;
}

// The numbers of scene_gt_info.json for an instance whose visible part is `visible`.
SynthAnnotation annotation(const PaddedRaster& p, std::span<const uint8_t> visible,
                           const MaskStats& whole, int width, int height) {
  const MaskStats seen = compute_mask_stats(visible, {}, width, height);
  SynthAnnotation a{.bbox_visib = seen.bbox, .px_count_all = whole.area, .px_count_visib = seen.area};
  if (whole.bbox)
    a.bbox_obj = BoundingBox{whole.bbox->x - p.x, whole.bbox->y - p.y, whole.bbox->width,
                             whole.bbox->height};
  if (whole.area > 0) a.visib_fract = std::min(1.0, double(seen.area) / whole.area);
  return a;
}

// Writes image `im_id` (rgb, and mask and mask_visib of each instance) and returns its
// annotations. `light` is null for the headlight.
std::vector<SynthAnnotation> write_image(const SynthConfig& c, const PaddedRaster& p, int im_id,
                                         const Scene& scene, const std::vector<ModelShape>& shapes,
                                         std::span<const InstanceRender> instances,
                                         const ImageLight* light) {
  const Composite image = compose(c, im_id, instances, light);
  const fs::path dir = scene_dir(c);
  write_png(dir / "rgb" / fmt::format("{:06d}.png", im_id), image.rgb.pixels, c.width, c.height, 3);
  std::vector<uint16_t> depth(image.owner.size(), 0);  // in kSynthDepthScale units; 0: no measurement
  for (size_t px = 0; px < depth.size(); ++px)
    if (image.owner[px])
      depth[px] = uint16_t(std::clamp(std::lround(instances[image.owner[px] - 1].depth[px] / kSynthDepthScale), 0l, 65535l));
  write_png16(dir / "depth" / fmt::format("{:06d}.png", im_id), depth, c.width, c.height);
  std::vector<SynthAnnotation> annotations;
  std::vector<uint8_t> visible(image.owner.size());
  for (size_t j = 0; j < instances.size(); ++j) {
    for (size_t px = 0; px < visible.size(); ++px) visible[px] = image.owner[px] == j + 1 ? 255 : 0;
    SynthAnnotation a = annotation(p, visible, instances[j].whole, c.width, c.height);
    a.im_id = im_id;
    a.gt_index = int(j);
    a.obj_id = shapes[scene[j].object].obj_id;
    a.pose = scene[j].pose;
    annotations.push_back(a);
    const std::string name = fmt::format("{:06d}_{:06d}.png", im_id, j);
    write_png(dir / "mask" / name, instances[j].mask, c.width, c.height, 1);
    write_png(dir / "mask_visib" / name, visible, c.width, c.height, 1);
  }
  return annotations;
}

}  // namespace

Intrinsics linemod_camera(int width, int height) {
  const Intrinsics linemod{572.4114, 573.57043, 325.2611, 242.04899};
  return crop_intrinsics(linemod, Window{0, 0, 640, 480}, width, height);
}

Image8 random_background(int width, int height, std::mt19937& rng) {
  std::vector<glm::vec3> px(size_t(width) * height);
  paint_gradient(px, width, height, rng);
  const int ellipses = std::uniform_int_distribution<int>(20, 60)(rng);
  for (int i = 0; i < ellipses; ++i) paint_ellipse(px, width, height, rng);
  Image8 out{width, height, 3, std::vector<uint8_t>(px.size() * 3)};
  for (size_t p = 0; p < px.size(); ++p)
    for (int ch = 0; ch < 3; ++ch)
      out.pixels[3 * p + ch] = uint8_t(std::clamp(std::lround(px[p][ch]), 0l, 255l));
  return out;
}

std::vector<SynthAnnotation> write_synthetic_dataset(vulkan::Context& ctx, const SynthConfig& input,
                                                     const SynthProgress& progress) {
  const SynthConfig config = with_camera(input);
  check_numbers(config);
  const std::vector<SynthObject> objects = scene_objects(config);
  check_output(config);
  std::vector<Mesh> meshes;
  std::vector<ModelShape> shapes;  // point into `meshes`, so made once all are loaded
  for (const SynthObject& o : objects) meshes.push_back(load_mesh(o.mesh));
  for (size_t i = 0; i < objects.size(); ++i) {
    shapes.push_back(model_shape(meshes[i], objects[i].obj_id));
    check_margin(config, shapes.back());
  }
  const auto rotations = source_rotations(config, objects);
  const PaddedRaster padded = padded_raster(config);
  const std::vector<Scene> scenes = draw_scenes(config, shapes, rotations, padded);
  std::vector<ImageLight> lights;
  for (int i = 0; config.lighting && i < config.images; ++i) lights.push_back(draw_light(config, i));

  const int per_image = std::min(config.per_image, int(objects.size()));
  const int batch = batch_size(ctx, config, padded, per_image);
  GpuMeshTable table(ctx, meshes);
  SynthRenderer renderer(ctx, config, padded, batch * per_image);
  std::vector<std::string> plys;
  for (const SynthObject& o : objects) plys.push_back(read_bytes(o.mesh));
  prepare_output(config);
  write_models(config, objects, meshes, plys);

  if (progress) progress(0, config.images);
  std::vector<SynthAnnotation> annotations;
  for (int first = 0; first < config.images; first += batch) {
    const int n = std::min(batch, config.images - first);
    const std::span<const ImageLight> batch_lights =
        lights.empty() ? std::span<const ImageLight>() : std::span(lights).subspan(first, n);
    renderer.render(table, std::span(scenes).subspan(first, n), batch_lights);
    const ImageBatchView images = renderer.images();
    const std::vector<MaskStats> whole = renderer.whole();
    for (int i = 0, h = 0; i < n; h += int(scenes[first + i++].size())) {
      const Scene& scene = scenes[first + i];
      const auto written = write_image(config, padded, first + i, scene, shapes,
                                       instance_renders(images, whole, h, scene.size()),
                                       lights.empty() ? nullptr : &lights[first + i]);
      annotations.insert(annotations.end(), written.begin(), written.end());
    }
    if (progress) progress(first + n, config.images);
  }
  // Last, so that an interrupted run leaves no scene_gt.json claiming images that are missing.
  write_scene_files(config, annotations);
  return annotations;
}

}  // namespace posefree
