#include "envs/bop_dataset.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <iterator>
#include <set>
#include <utility>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
// Only the declarations, for stbi_info (reads an image's size from its header without decoding
// it); engine/image_io.cpp holds the one stb_image implementation.
#include <stb/stb_image.h>

namespace posefree {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Where a value comes from, for error messages. The text is built only when something fails,
// so that reading a large dataset pays nothing for it. -1 marks what does not apply.
struct Where {
  const fs::path* file = nullptr;
  int scene_id = -1, im_id = -1, gt_index = -1, obj_id = -1;

  [[noreturn]] void fail(const std::string& problem) const {
    std::string context;
    const auto add = [&](const char* what, int id) {
      if (id >= 0) context += fmt::format("{}{} {}", context.empty() ? "" : ", ", what, id);
    };
    add("scene", scene_id);
    add("image", im_id);
    add("annotation", gt_index);
    add("object", obj_id);
    throw BopError(file->string() + ": " + (context.empty() ? "" : context + ": ") + problem);
  }
};

json read_json(const fs::path& path, const std::string& why_needed) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw BopError(path.string() + (fs::exists(path) ? " cannot be read: " : " not found: ") +
                   why_needed);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers beyond double
    throw BopError(path.string() + " is not valid JSON (" + e.what() +
                   "): repair or replace the file");
  }
}

// What a JSON value is, for "expected X, got Y" messages.
std::string describe(const json& j) {
  return j.is_array() ? fmt::format("an array of {}", j.size()) : std::string(j.type_name());
}

const json& field(const json& j, const char* key, const Where& where) {
  if (!j.is_object())
    where.fail(fmt::format("expected a JSON object with \"{}\", got {}", key, describe(j)));
  const auto it = j.find(key);
  if (it == j.end()) where.fail(fmt::format("has no \"{}\"", key));
  return *it;
}

// JSON cannot hold NaN or infinity and the parser rejects numbers beyond double's range, so
// every number read here is finite.
double number(const json& j, const char* key, const Where& where) {
  const json& value = field(j, key, where);
  if (!value.is_number())
    where.fail(fmt::format("\"{}\" must be a number, got {}", key, describe(value)));
  return value.get<double>();
}

int integer(const json& j, const char* key, const Where& where) {
  const json& value = field(j, key, where);
  if (!value.is_number_integer() || value.get<int64_t>() < 0 || value.get<int64_t>() > INT32_MAX)
    where.fail(fmt::format("\"{}\" must be a non-negative integer, got {}", key, value.dump()));
  return value.get<int>();
}

// `list`, the value of `key` (or of its item `item` when item >= 0), as N numbers.
template <size_t N>
std::array<double, N> as_numbers(const json& list, const char* key, int item, const Where& where) {
  const auto name = [&] {
    return item < 0 ? fmt::format("\"{}\"", key) : fmt::format("\"{}\"[{}]", key, item);
  };
  if (!list.is_array() || list.size() != N)
    where.fail(fmt::format("{} must be an array of {} numbers, got {}", name(), N, describe(list)));
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) {
    if (!list[i].is_number()) where.fail(fmt::format("{}[{}] is not a number", name(), i));
    out[i] = list[i].get<double>();
  }
  return out;
}

template <size_t N>
std::array<double, N> numbers(const json& j, const char* key, const Where& where) {
  return as_numbers<N>(field(j, key, where), key, -1, where);
}

BoundingBox bbox(const json& j, const char* key, const Where& where) {
  const auto b = numbers<4>(j, key, where);
  return {int(std::lround(b[0])), int(std::lround(b[1])), int(std::lround(b[2])),
          int(std::lround(b[3]))};
}

// BOP keys objects and images by their decimal id, as JSON object keys.
int parse_id(const std::string& key, const Where& where) {
  int id = -1;
  const auto [end, error] = std::from_chars(key.data(), key.data() + key.size(), id);
  if (error != std::errc() || end != key.data() + key.size() || id < 0)
    where.fail(fmt::format("key \"{}\" is not a non-negative integer id", key));
  return id;
}

// The entries of a JSON object keyed by id, in id order (JSON keys sort as text: "10" < "9").
std::map<int, const json*> entries_by_id(const json& j, const Where& where) {
  if (!j.is_object()) where.fail("expected a JSON object keyed by id, got " + describe(j));
  std::map<int, const json*> out;
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!out.emplace(parse_id(it.key(), where), &*it).second)
      where.fail(fmt::format("id {} is listed twice", it.key()));
  return out;
}

std::string model_file_name(int obj_id) { return fmt::format("obj_{:06d}.ply", obj_id); }

// An optional list of a models_info.json entry.
const json* optional_list(const json& entry, const char* key, const Where& where) {
  const auto it = entry.find(key);
  if (it == entry.end()) return nullptr;
  if (!it->is_array()) where.fail(fmt::format("\"{}\" must be a list, got {}", key, describe(*it)));
  return &*it;
}

// models_info.json's symmetries (BOP): "symmetries_discrete", 4x4 row-major transforms of the
// model frame (translation in mm); "symmetries_continuous", {"axis": [3], "offset": [3] (mm)}.
void read_symmetries(const json& entry, const Where& where, BopObjectInfo& object) {
  if (const json* list = optional_list(entry, "symmetries_discrete", where))
    for (size_t i = 0; i < list->size(); ++i) {
      const auto m = as_numbers<16>((*list)[i], "symmetries_discrete", int(i), where);
      object.symmetries_discrete.push_back(
          pose_from_bop({m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]}, {m[3], m[7], m[11]}));
    }
  if (const json* list = optional_list(entry, "symmetries_continuous", where))
    for (size_t i = 0; i < list->size(); ++i) {
      const json& sym = (*list)[i];
      const auto axis = numbers<3>(sym, "axis", where);
      const auto offset = numbers<3>(sym, "offset", where);
      const glm::dvec3 a{axis[0], axis[1], axis[2]};
      if (!(glm::length(a) > 0))
        where.fail(fmt::format("\"symmetries_continuous\"[{}]: \"axis\" must not be zero", i));
      object.symmetries_continuous.push_back({glm::normalize(a), {offset[0], offset[1], offset[2]}});
    }
}

// models_info.json's objects that have a mesh in models/, by id.
std::map<int, BopObjectInfo> read_objects(const fs::path& root) {
  const fs::path path = root / "models" / "models_info.json";
  const json info = read_json(path, "a BOP dataset lists its objects (diameter, extents) there");
  std::map<int, BopObjectInfo> objects;
  for (const auto& [id, entry] : entries_by_id(info, {.file = &path})) {
    const Where where{.file = &path, .obj_id = id};
    BopObjectInfo object{.obj_id = id, .diameter_mm = number(*entry, "diameter", where)};
    if (!(object.diameter_mm > 0)) where.fail("\"diameter\" must be positive");
    object.min = {number(*entry, "min_x", where), number(*entry, "min_y", where),
                  number(*entry, "min_z", where)};
    object.size = {number(*entry, "size_x", where), number(*entry, "size_y", where),
                   number(*entry, "size_z", where)};
    read_symmetries(*entry, where, object);
    object.model = root / "models" / model_file_name(id);
    if (!fs::exists(object.model)) continue;  // its annotations are skipped, with a notice
    const fs::path eval = root / "models_eval" / model_file_name(id);
    if (fs::exists(eval)) object.model_eval = eval;
    objects.emplace(id, std::move(object));
  }
  return objects;
}

// The objects the caller asked for; all of them must have a mesh.
std::map<int, BopObjectInfo> select_objects(const std::map<int, BopObjectInfo>& with_mesh,
                                            const std::vector<int>& wanted, const fs::path& root) {
  if (wanted.empty()) return with_mesh;
  std::map<int, BopObjectInfo> out;
  for (const int id : wanted) {
    const auto it = with_mesh.find(id);
    if (it == with_mesh.end()) {
      std::vector<int> ids;  // (not std::views::keys: clang 14, the fuzz build's, rejects it with libstdc++ 12)
      for (const auto& [known, _] : with_mesh) ids.push_back(known);
      throw BopError(fmt::format(
          "object {} was asked for but has no mesh in {} or no entry in its models_info.json; "
          "objects with a mesh: {}",
          id, (root / "models").string(), fmt::join(ids, ", ")));
    }
    out.emplace(id, it->second);
  }
  return out;
}

// camera.json, optional: the image size (so that no image header has to be read) and the
// depth scale for images whose scene_camera.json entry has none. Without it the size comes
// from each rgb file's header and the depth scale is 1.
struct CameraDefaults {
  int width = 0, height = 0;  // 0: unknown
  double depth_scale = 1;
};

CameraDefaults read_camera_defaults(const fs::path& root) {
  const fs::path path = root / "camera.json";
  CameraDefaults out;
  if (!fs::exists(path)) return out;
  const json camera = read_json(path, "it gives the image size and depth scale");
  const Where where{.file = &path};
  if (!camera.is_object()) where.fail("expected a JSON object, got " + describe(camera));
  if (camera.contains("width") || camera.contains("height")) {
    out.width = integer(camera, "width", where);
    out.height = integer(camera, "height", where);
    if (out.width == 0 || out.height == 0) where.fail("width and height must be positive");
  }
  if (camera.contains("depth_scale")) out.depth_scale = number(camera, "depth_scale", where);
  return out;
}

// The split's scene folders (named by their id, e.g. 000002), in id order.
std::map<int, fs::path> scene_folders(const fs::path& split_dir) {
  if (!fs::is_directory(split_dir))
    throw BopError(split_dir.string() +
                   " not found: the split (--split) names the folder under the dataset root "
                   "that holds the scene folders (test, train_pbr, ...)");
  std::map<int, fs::path> scenes;
  for (const auto& entry : fs::directory_iterator(split_dir)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_directory() && !name.empty() &&
        std::all_of(name.begin(), name.end(), [](char c) { return c >= '0' && c <= '9'; }))
      scenes.emplace(parse_id(name, {.file = &split_dir}), entry.path());
  }
  if (scenes.empty())
    throw BopError(split_dir.string() +
                   " holds no scene folders (000001, ...): is it a BOP split?");
  return scenes;
}

Intrinsics read_intrinsics(const json& camera, const Where& where) {
  const auto K = numbers<9>(camera, "cam_K", where);
  // The renderers model a pinhole without skew: [fx 0 cx; 0 fy cy; 0 0 1].
  if (K[1] != 0 || K[3] != 0 || K[6] != 0 || K[7] != 0 || K[8] != 1 || !(K[0] > 0 && K[4] > 0))
    where.fail("\"cam_K\" must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] with fx, fy > 0");
  return intrinsics_from_K(K);
}

// The camera of one image from its scene's parsed scene_camera.json (`where` names the file).
void read_camera(BopImage& image, const json& camera, const CameraDefaults& defaults, const Where& where) {
  image.K = read_intrinsics(camera, where);
  image.depth_scale = camera.contains("depth_scale") ? number(camera, "depth_scale", where) : defaults.depth_scale;
}

// BOP stores colour images as PNG (LM-O, rendered splits) or JPEG (some real splits).
fs::path find_rgb(const fs::path& scene_dir, int scene_id, int im_id) {
  const fs::path stem = scene_dir / "rgb" / fmt::format("{:06d}", im_id);
  for (const char* ext : {".png", ".jpg"}) {
    fs::path path = stem;
    path += ext;
    if (fs::exists(path)) return path;
  }
  throw BopError(
      fmt::format("{}.png (or .jpg) not found: scene {} image {} is annotated (scene_gt.json, or "
                  "the estimates refined), so its colour image must be there",
                  stem.string(), scene_id, im_id));
}

// The image's depth map, or an empty path when the scene has none.
fs::path find_depth(const fs::path& scene_dir, int im_id) {
  fs::path path = scene_dir / "depth" / fmt::format("{:06d}.png", im_id);
  return fs::exists(path) ? path : fs::path{};
}

void set_image_size(BopImage& image, const CameraDefaults& camera) {
  if (camera.width > 0) {
    image.width = camera.width;
    image.height = camera.height;
    return;
  }
  int channels = 0;
  if (!stbi_info(image.rgb.c_str(), &image.width, &image.height, &channels))
    throw BopError(image.rgb.string() + ": cannot read the image size from its header (" +
                   stbi_failure_reason() + "): replace the file, or give width and height in " +
                   "camera.json");
}

// The mask file of one annotation, or an empty path when the scene has none.
fs::path mask_file(const fs::path& folder, bool folder_exists, int im_id, int gt_index) {
  if (!folder_exists) return {};
  fs::path path = folder / fmt::format("{:06d}_{:06d}.png", im_id, gt_index);
  return fs::exists(path) ? path : fs::path{};
}

// The JSON files of one scene, parsed, with the entries of each by image id. Not copyable:
// the maps point into the parsed documents.
struct SceneFiles {
  SceneFiles(int scene_id, const fs::path& dir, bool need_info)
      : gt_path(dir / "scene_gt.json"),
        camera_path(dir / "scene_camera.json"),
        info_path(dir / "scene_gt_info.json"),
        has_info(fs::exists(info_path)),
        has_mask(fs::is_directory(dir / "mask")),
        has_mask_visib(fs::is_directory(dir / "mask_visib")) {
    if (!has_info && need_info)
      throw BopError(info_path.string() +
                     " not found: min_visib_fract needs the visible fractions it holds; add the "
                     "file or set min_visib_fract to 0");
    gt_json = read_json(gt_path, "every scene of a BOP split needs its ground-truth poses there");
    camera_json = read_json(camera_path, "every scene of a BOP split needs its cameras there");
    gt = entries_by_id(gt_json, {.file = &gt_path, .scene_id = scene_id});
    camera = entries_by_id(camera_json, {.file = &camera_path, .scene_id = scene_id});
    if (has_info) {
      info_json = read_json(info_path, "it holds the visible fractions and boxes");
      info = entries_by_id(info_json, {.file = &info_path, .scene_id = scene_id});
    }
  }
  SceneFiles(const SceneFiles&) = delete;
  SceneFiles& operator=(const SceneFiles&) = delete;

  fs::path gt_path, camera_path, info_path;
  bool has_info, has_mask, has_mask_visib;
  json gt_json, camera_json, info_json;
  std::map<int, const json*> gt, camera, info;  // info is empty when has_info is false
};

// Reads the scenes of a split into images, keeping the annotations the options ask for.
class SceneReader {
 public:
  SceneReader(const BopDatasetOptions& options, const std::map<int, BopObjectInfo>& with_mesh,
              const std::map<int, BopObjectInfo>& kept, CameraDefaults camera)
      : options_(options), with_mesh_(with_mesh), kept_(kept), camera_(camera) {}

  void read_scene(int scene_id, const fs::path& dir, std::vector<BopImage>& images) {
    const SceneFiles files(scene_id, dir, options_.min_visib_fract > 0);
    for (const auto& [im_id, gt_list] : files.gt) {
      BopImage image = read_image(files, scene_id, im_id, *gt_list);
      if (image.annotations.empty()) continue;
      image.rgb = find_rgb(dir, scene_id, im_id);
      image.depth = find_depth(dir, im_id);
      set_image_size(image, camera_);
      images.push_back(std::move(image));
    }
  }

  // One notice per object whose annotations were dropped for want of a mesh.
  void log_skipped() const {
    for (const auto& [obj_id, count] : skipped_) {
      const bool mesh = fs::exists(options_.root / "models" / model_file_name(obj_id));
      spdlog::warn("object {} has {}: its {} annotations in {} are skipped", obj_id,
                   mesh ? "no entry in models/models_info.json" : "no mesh in models/", count,
                   (options_.root / options_.split).string());
    }
  }

 private:
  BopImage read_image(const SceneFiles& f, int scene_id, int im_id, const json& gt_list) {
    BopImage image{.scene_id = scene_id, .im_id = im_id};
    const Where camera_where{.file = &f.camera_path, .scene_id = scene_id, .im_id = im_id};
    const auto camera = f.camera.find(im_id);
    if (camera == f.camera.end())
      camera_where.fail(
          "no entry for this image, which scene_gt.json annotates: both files must "
          "list the same images");
    read_camera(image, *camera->second, camera_, camera_where);

    const Where gt_where{.file = &f.gt_path, .scene_id = scene_id, .im_id = im_id};
    if (!gt_list.is_array())
      gt_where.fail("expected an array of annotations, got " + describe(gt_list));
    const json* info_list =
        find_info(f, gt_list.size(), {.file = &f.info_path, .scene_id = scene_id, .im_id = im_id});
    for (size_t i = 0; i < gt_list.size(); ++i) {
      BopAnnotation a = read_annotation(f, gt_list[i], info_list ? &(*info_list)[i] : nullptr,
                                        scene_id, im_id, int(i));
      if (keep(a)) image.annotations.push_back(std::move(a));
    }
    return image;
  }

  // The image's scene_gt_info.json list, which must match its scene_gt.json list entry for
  // entry; nullptr when the scene has no scene_gt_info.json.
  static const json* find_info(const SceneFiles& f, size_t gt_count, const Where& where) {
    if (!f.has_info) return nullptr;
    const auto it = f.info.find(where.im_id);
    if (it == f.info.end())
      where.fail(
          "no entry for this image, which scene_gt.json annotates: both files must list "
          "the same images");
    if (!it->second->is_array() || it->second->size() != gt_count)
      where.fail(fmt::format("expected an array of {} entries, one per scene_gt.json "
                             "annotation, got {}",
                             gt_count, describe(*it->second)));
    return it->second;
  }

  static BopAnnotation read_annotation(const SceneFiles& f, const json& gt, const json* info,
                                       int scene_id, int im_id, int gt_index) {
    const Where where{
        .file = &f.gt_path, .scene_id = scene_id, .im_id = im_id, .gt_index = gt_index};
    BopAnnotation a{.scene_id = scene_id,
                    .im_id = im_id,
                    .obj_id = integer(gt, "obj_id", where),
                    .gt_index = gt_index};
    a.pose = pose_from_bop(numbers<9>(gt, "cam_R_m2c", where), numbers<3>(gt, "cam_t_m2c", where));
    if (!is_valid_pose(a.pose, kRotationTolerance))
      where.fail(
          fmt::format("\"cam_R_m2c\" is not a rotation matrix (orthonormal, det +1, within "
                      "{}): fix or remove this annotation",
                      kRotationTolerance));
    if (info) {
      const Where info_where{
          .file = &f.info_path, .scene_id = scene_id, .im_id = im_id, .gt_index = gt_index};
      a.bbox_obj = bbox(*info, "bbox_obj", info_where);
      a.bbox_visib = bbox(*info, "bbox_visib", info_where);
      a.visib_fract = number(*info, "visib_fract", info_where);
    }
    const fs::path dir = f.gt_path.parent_path();
    a.mask = mask_file(dir / "mask", f.has_mask, im_id, gt_index);
    a.mask_visib = mask_file(dir / "mask_visib", f.has_mask_visib, im_id, gt_index);
    return a;
  }

  bool keep(const BopAnnotation& a) {
    if (kept_.contains(a.obj_id))
      return options_.min_visib_fract <= 0 || a.visib_fract >= options_.min_visib_fract;
    if (!with_mesh_.contains(a.obj_id)) ++skipped_[a.obj_id];  // not just filtered out
    return false;
  }

  const BopDatasetOptions& options_;
  const std::map<int, BopObjectInfo>& with_mesh_;  // every object that has a mesh
  const std::map<int, BopObjectInfo>& kept_;       // those of them the options keep
  CameraDefaults camera_;
  std::map<int, int> skipped_;  // object id -> annotations dropped because it has no mesh
};

void check_options(const BopDatasetOptions& options) {
  if (!(options.min_visib_fract >= 0 && options.min_visib_fract <= 1))
    throw std::invalid_argument(
        fmt::format("min_visib_fract must be in [0, 1], got {}", options.min_visib_fract));
  if (!fs::is_directory(options.root))
    throw BopError("BOP dataset folder " + options.root.string() +
                   " not found: pass the folder that holds models/ and the split folders");
}

// splitmix64's finaliser: a fixed, well-mixed hash, so that split_annotations is the same on
// every platform (std::shuffle's use of the generator is implementation-defined).
uint64_t mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Whether any of a split's scene folders holds a scene_gt.json.
bool any_ground_truth(const std::map<int, fs::path>& scenes) {
  return std::any_of(scenes.begin(), scenes.end(), [](const auto& s) { return fs::exists(s.second / "scene_gt.json"); });
}

}  // namespace

bool split_has_ground_truth(const fs::path& root, const std::string& split) {
  return any_ground_truth(scene_folders(root / split));
}

BopDataset BopDataset::open_estimates(const BopDatasetOptions& options, std::span<const BopResult> estimates) {
  check_options(options);
  if (options.min_visib_fract > 0)
    throw std::invalid_argument("a minimum visible fraction needs ground truth (scene_gt_info.json); "
                                "data without it is refined whole (min_visib_fract 0)");
  const std::map<int, BopObjectInfo> with_mesh = read_objects(options.root);
  BopDataset dataset;
  dataset.has_ground_truth_ = false;
  dataset.objects_ = select_objects(with_mesh, options.objects, options.root);
  const CameraDefaults defaults = read_camera_defaults(options.root);
  const std::map<int, fs::path> scenes = scene_folders(options.root / options.split);

  std::map<std::pair<int, int>, BopImage> images;
  // Per scene, read when first needed: its parsed scene_camera.json and the entries by image id
  // (pointers into the parsed document, which a std::map node keeps in place).
  std::map<int, json> camera_files;
  std::map<int, std::map<int, const json*>> cameras;
  std::set<int> without_mesh;
  for (const BopResult& r : estimates) {
    if (!dataset.objects_.contains(r.obj_id)) {
      if (!with_mesh.contains(r.obj_id)) without_mesh.insert(r.obj_id);
      continue;
    }
    const auto scene = scenes.find(r.scene_id);
    if (scene == scenes.end())
      throw BopError(fmt::format("results line {}: scene {} has no folder in {}", r.line, r.scene_id,
                                 (options.root / options.split).string()));
    const fs::path camera_path = scene->second / "scene_camera.json";
    if (!cameras.contains(r.scene_id)) {
      const json& file = camera_files[r.scene_id] =
          read_json(camera_path, "every scene of a BOP split needs its cameras there");
      cameras.emplace(r.scene_id, entries_by_id(file, {.file = &camera_path, .scene_id = r.scene_id}));
    }
    auto [it, added] = images.try_emplace({r.scene_id, r.im_id});
    BopImage& image = it->second;
    if (added) {
      const Where where{.file = &camera_path, .scene_id = r.scene_id, .im_id = r.im_id};
      const auto& camera = cameras.at(r.scene_id);
      const auto entry = camera.find(r.im_id);
      if (entry == camera.end())
        where.fail(fmt::format("no entry for this image, which results line {} estimates", r.line));
      image = {.scene_id = r.scene_id, .im_id = r.im_id};
      read_camera(image, *entry->second, defaults, where);
      image.rgb = find_rgb(scene->second, r.scene_id, r.im_id);
      image.depth = find_depth(scene->second, r.im_id);
      set_image_size(image, defaults);
    }
    image.annotations.push_back({.scene_id = r.scene_id, .im_id = r.im_id, .obj_id = r.obj_id,
                                 .gt_index = int(image.annotations.size()), .pose = r.pose,
                                 .has_ground_truth = false, .score = r.score});
  }
  for (const int obj_id : without_mesh)
    spdlog::warn("object {} has no mesh in {}: its estimates are skipped", obj_id, (options.root / "models").string());
  if (images.empty())
    throw BopError(fmt::format("none of the {} estimates is of an object kept in {} (objects with a mesh, "
                               "and the ones asked for)", estimates.size(), options.root.string()));
  for (auto& [key, image] : images) dataset.images_.push_back(std::move(image));  // (scene, image) order
  return dataset;
}

const BopImage* BopDataset::find_image(int scene_id, int im_id) const {
  const auto it = std::lower_bound(images_.begin(), images_.end(), std::pair{scene_id, im_id},
                                   [](const BopImage& im, const std::pair<int, int>& key) {
                                     return std::pair{im.scene_id, im.im_id} < key;
                                   });
  return it != images_.end() && it->scene_id == scene_id && it->im_id == im_id ? &*it : nullptr;
}

const BopImage& BopDataset::image_of(const BopAnnotation& a) const {
  if (const BopImage* im = find_image(a.scene_id, a.im_id)) return *im;
  throw BopError(fmt::format("scene {} image {} is not in the dataset", a.scene_id, a.im_id));
}

BopDataset BopDataset::open(const BopDatasetOptions& options) {
  check_options(options);
  const std::map<int, BopObjectInfo> with_mesh = read_objects(options.root);
  BopDataset dataset;
  dataset.objects_ = select_objects(with_mesh, options.objects, options.root);
  SceneReader reader(options, with_mesh, dataset.objects_, read_camera_defaults(options.root));
  const std::map<int, fs::path> scenes = scene_folders(options.root / options.split);
  if (!any_ground_truth(scenes))
    throw BopError((options.root / options.split).string() +
                   " has no ground truth (no scene folder holds a scene_gt.json): accuracy, training and "
                   "targets rendered from the ground truth need it; posefree refine --init FILE.csv refines "
                   "estimates on data without it (docs/refining_your_data.md)");
  for (const auto& [scene_id, dir] : scenes) reader.read_scene(scene_id, dir, dataset.images_);
  reader.log_skipped();
  return dataset;
}

std::vector<const BopAnnotation*> BopDataset::annotations() const {
  std::vector<const BopAnnotation*> out;
  for (const BopImage& image : images_)
    for (const BopAnnotation& a : image.annotations) out.push_back(&a);
  return out;
}

void BopDataset::merge(const BopDataset& other) {
  for (const BopImage& image : other.images_)
    if (find_image(image.scene_id, image.im_id))
      throw BopError(fmt::format("cannot merge datasets: both hold scene {} image {} (give one of them other "
                                 "scene ids)", image.scene_id, image.im_id));
  images_.insert(images_.end(), other.images_.begin(), other.images_.end());
  std::sort(images_.begin(), images_.end(), [](const BopImage& a, const BopImage& b) {
    return std::pair{a.scene_id, a.im_id} < std::pair{b.scene_id, b.im_id};
  });
  objects_.insert(other.objects_.begin(), other.objects_.end());  // keeps existing ids
  has_ground_truth_ = has_ground_truth_ && other.has_ground_truth_;
}

Split split_annotations(const std::vector<const BopAnnotation*>& annotations, double test_fraction,
                        uint64_t seed) {
  if (!(test_fraction >= 0 && test_fraction <= 1))
    throw std::invalid_argument(
        fmt::format("test_fraction must be in [0, 1], got {}", test_fraction));
  using ImageKey = std::pair<int, int>;               // (scene_id, im_id)
  std::vector<std::pair<uint64_t, ImageKey>> ranked;  // images in a seeded pseudo-random order
  std::set<ImageKey> seen;
  for (const BopAnnotation* a : annotations) {
    const ImageKey key{a->scene_id, a->im_id};
    if (!seen.insert(key).second) continue;
    const uint64_t id = (uint64_t(uint32_t(key.first)) << 32) | uint32_t(key.second);
    ranked.emplace_back(mix(seed ^ mix(id)), key);
  }
  std::sort(ranked.begin(), ranked.end());  // ties (vanishingly rare) broken by the key
  const auto test_count = size_t(std::llround(test_fraction * double(ranked.size())));
  std::set<ImageKey> test_images;
  for (size_t i = 0; i < test_count; ++i) test_images.insert(ranked[i].second);
  Split split;
  for (const BopAnnotation* a : annotations)
    (test_images.contains({a->scene_id, a->im_id}) ? split.test : split.train).push_back(a);
  return split;
}

}  // namespace posefree
