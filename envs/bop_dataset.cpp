#include "envs/bop_dataset.h"

#include <algorithm>
#include <set>
#include <utility>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
// Only the declarations, for stbi_info (reads an image's size from its header without decoding
// it); engine/image_io.cpp holds the one stb_image implementation.
#include <stb/stb_image.h>

#include "envs/bop_json.h"
#include "envs/bop_models.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using bop_json::Where, bop_json::bbox, bop_json::describe, bop_json::entries_by_id, bop_json::integer,
    bop_json::number, bop_json::numbers, bop_json::parse_id, bop_json::read_json;
using bop_models::read_objects, bop_models::select_objects;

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
      const bool mesh = fs::exists(options_.root / "models" / bop_model_file_name(obj_id));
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

// Whether any of a split's scene folders holds a scene_gt.json.
bool any_ground_truth(const std::map<int, fs::path>& scenes) {
  return std::any_of(scenes.begin(), scenes.end(), [](const auto& s) { return fs::exists(s.second / "scene_gt.json"); });
}

}  // namespace

std::string bop_model_file_name(int obj_id) { return fmt::format("obj_{:06d}.ply", obj_id); }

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

}  // namespace posefree
