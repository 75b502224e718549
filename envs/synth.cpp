#include "envs/synth.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numbers>
#include <span>
#include <stdexcept>
#include <string>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "engine/batch_renderer.h"
#include "engine/image_export.h"
#include "engine/mask_reducer.h"
#include "engine/mesh.h"
#include "engine/views.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;
// Insertion order keeps image ids in numeric order ("2" before "10"), as BOP's own files have it.
using json = nlohmann::ordered_json;

constexpr int kSceneId = 1;
// Draws per image before giving up on fitting the object into the padded raster; with sane
// settings nearly every draw fits, so running out means the settings cannot work.
constexpr int kMaxPoseDraws = 1000;
// Separates each image's background stream from the pose stream of the same seed.
constexpr uint32_t kBackgroundStream = 0x62676e64;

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

void check_numbers(const SynthConfig& c) {
  if (c.images < 1 || c.images > 1000000)
    bad_config(fmt::format("images must be in 1..1000000 (BOP's 6-digit ids), got {}", c.images));
  if (c.obj_id < 1 || c.obj_id > 999999)
    bad_config(fmt::format("obj_id must be in 1..999999, got {}", c.obj_id));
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
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char ch) { return std::tolower(ch); });
  return s;
}

void check_paths(const SynthConfig& c) {
  if (!fs::is_regular_file(c.mesh)) bad_config("mesh file '" + c.mesh.string() + "' not found");
  // models/ must hold a PLY; converting other formats is not implemented.
  if (lower(c.mesh.extension().string()) != ".ply")
    bad_config("mesh '" + c.mesh.string() +
               "' is not a .ply: only PLY meshes are copied into models/ for now; convert it");
  if (c.out.empty()) bad_config("no output folder given");
  if (fs::exists(c.out) && !fs::is_directory(c.out))
    bad_config("output '" + c.out.string() + "' exists and is not a folder");
  if (fs::is_directory(c.out) && !fs::is_empty(c.out) && !c.overwrite)
    bad_config("output folder '" + c.out.string() +
               "' is not empty: choose a new one, or allow overwriting (--overwrite) to replace "
               "its camera.json, models/ and train/");
}

// What the pose draw needs of the model: its box centre, size and corners (object frame).
struct ModelShape {
  glm::dvec3 centre{0.0};
  double radius = 0;  // half the diameter: the object's size for the margin
  std::array<glm::dvec3, 8> corners;
};

ModelShape model_shape(const Mesh& mesh) {
  const Bounds b = mesh_bounds(mesh);
  ModelShape m{(glm::dvec3(b.min) + glm::dvec3(b.max)) * 0.5, mesh_diameter(mesh) / 2, {}};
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
    bad_config(fmt::format("at {} mm the object (diameter {:.1f} mm) is too large for a {}x{} image "
                           "with centre_margin {}: increase the minimum distance",
                           c.min_distance_mm, 2 * m.radius, c.width, c.height, c.centre_margin));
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

// One draw as the header describes; the caller checks that it fits.
Pose draw_pose(std::mt19937& rng, const SynthConfig& c, const ModelShape& m) {
  using U = std::uniform_real_distribution<double>;
  Pose pose;
  pose.R = random_rotation(rng);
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

// All poses, image by image from one stream, so the dataset does not depend on the batch size.
std::vector<Pose> draw_poses(const SynthConfig& c, const ModelShape& m, const PaddedRaster& p) {
  std::mt19937 rng(c.seed);
  std::vector<Pose> poses;
  for (int i = 0; i < c.images; ++i) {
    for (int draw = 0;; ++draw) {
      if (draw == kMaxPoseDraws)
        throw std::runtime_error(fmt::format(
            "synth: image {}: {} pose draws put part of the object (diameter {:.1f} mm) behind the "
            "near plane or more than half an image beyond the border: increase the distances",
            i, kMaxPoseDraws, 2 * m.radius));
      const Pose pose = draw_pose(rng, c, m);
      if (!fits(pose, m, p)) continue;
      poses.push_back(pose);
      break;
    }
  }
  return poses;
}

// Writes `text` beside `path` and renames it into place, so that a reader sees the whole file
// or none (an interrupted run leaves no half-written annotation file).
void write_atomically(const fs::path& path, const std::string& text) {
  fs::path tmp = path;
  tmp += ".tmp";
  std::ofstream out(tmp, std::ios::binary);
  out << text;
  out.close();  // flushes, so a full disk shows here
  std::error_code ec;
  if (out) fs::rename(tmp, path, ec);
  if (out && !ec) return;
  fs::remove(tmp, ec);
  throw std::runtime_error("synth: cannot write '" + path.string() + "'");
}

void write_json(const fs::path& path, const json& j) { write_atomically(path, j.dump(1) + "\n"); }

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
  fs::create_directories(scene_dir(c) / "rgb");
  fs::create_directories(scene_dir(c) / "mask_visib");
}

// The whole mesh file, read before prepare_output in case it lives in the models/ it empties.
std::string read_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (!in) throw std::runtime_error("synth: cannot read '" + path.string() + "'");
  return bytes;
}

void write_models(const SynthConfig& c, const Mesh& mesh, const std::string& ply) {
  write_atomically(c.out / "models" / fmt::format("obj_{:06d}.ply", c.obj_id), ply);
  const Bounds b = mesh_bounds(mesh);
  json info;
  info[std::to_string(c.obj_id)] = {
      {"diameter", mesh_diameter(mesh)},   {"min_x", b.min.x},
      {"min_y", b.min.y},                  {"min_z", b.min.z},
      {"size_x", double(b.max.x) - b.min.x}, {"size_y", double(b.max.y) - b.min.y},
      {"size_z", double(b.max.z) - b.min.z}};
  write_json(c.out / "models" / "models_info.json", info);
  write_json(c.out / "camera.json", {{"cx", c.K.cx}, {"cy", c.K.cy}, {"depth_scale", 1.0},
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
  for (const SynthAnnotation& a : annotations) {
    const std::string id = std::to_string(a.im_id);
    gt[id] = json::array({{{"cam_R_m2c", rotation_to_bop(a.pose.R)},
                           {"cam_t_m2c", {a.pose.t.x, a.pose.t.y, a.pose.t.z}},
                           {"obj_id", c.obj_id}}});
    camera[id] = {{"cam_K", K}, {"depth_scale", 1.0}};
    info[id] = json::array({{{"bbox_obj", bbox_json(a.bbox_obj)},
                             {"bbox_visib", bbox_json(a.bbox_visib)},
                             {"px_count_all", a.px_count_all},
                             {"px_count_visib", a.px_count_visib},
                             {"visib_fract", a.visib_fract}}});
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

// The object's shaded colour where its mask is set.
void composite(Image8& rgb, std::span<const uint8_t> mask, std::span<const uint8_t> colour) {
  for (size_t p = 0; p < mask.size(); ++p)
    if (mask[p]) std::copy_n(&colour[3 * p], 3, &rgb.pixels[3 * p]);
}

// Sensor-like noise over everything, so that a noise-free region does not mark the object.
void add_noise(Image8& rgb, int amplitude, std::mt19937& rng) {
  if (amplitude == 0) return;
  std::uniform_int_distribution<int> noise(-amplitude, amplitude);
  for (uint8_t& v : rgb.pixels) v = uint8_t(std::clamp(int(v) + noise(rng), 0, 255));
}

// ---- rendering ----

// Both renders of a batch in one submission: the image (mask and colour exported) and the
// padded raster (only its statistics read back).
class SynthRenderer {
 public:
  SynthRenderer(vulkan::Context& ctx, const SynthConfig& c, const PaddedRaster& p, int batch)
      : ctx_(ctx),
        c_(c),
        p_(p),
        image_(ctx, {.width = c.width, .height = c.height, .max_batch = batch}),
        padded_(ctx, {.width = p.width, .height = p.height, .max_batch = batch}),
        exporter_(ctx, image_, {.mask = true, .color = true}),
        whole_(ctx, padded_, nullptr) {}

  void render(const GpuMesh& mesh, std::span<const Pose> poses) {
    std::vector<Hypothesis> in_image, in_padded;
    for (const Pose& pose : poses) {
      in_image.push_back({pose, c_.K, -1});
      in_padded.push_back({pose, p_.K, -1});
    }
    ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      image_.record(cmd, mesh, in_image);
      exporter_.record(cmd);
      padded_.record(cmd, mesh, in_padded);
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

// As many per submission as asked and as the device holds at the padded size (the larger one).
int batch_size(const vulkan::Context& ctx, const SynthConfig& c, const PaddedRaster& p) {
  const int fit = BatchRenderer::max_batch_for(ctx, p.width, p.height);
  if (fit < 1)
    throw std::runtime_error(fmt::format(
        "synth: this device cannot hold one {}x{} raster (the padded render of a {}x{} image): "
        "use smaller images", p.width, p.height, c.width, c.height));
  return std::min({c.batch, c.images, fit});
}

// Writes image `im_id` (rgb and mask_visib) and returns its annotation.
SynthAnnotation write_image(const SynthConfig& c, const PaddedRaster& p, int im_id,
                            const Pose& pose, std::span<const uint8_t> mask,
                            std::span<const uint8_t> colour, const MaskStats& whole) {
  const MaskStats visible = compute_mask_stats(mask, {}, c.width, c.height);
  SynthAnnotation a{.im_id = im_id, .pose = pose, .bbox_visib = visible.bbox,
                    .px_count_all = whole.area, .px_count_visib = visible.area};
  if (whole.bbox)
    a.bbox_obj = BoundingBox{whole.bbox->x - p.x, whole.bbox->y - p.y, whole.bbox->width,
                             whole.bbox->height};
  if (whole.area > 0) a.visib_fract = std::min(1.0, double(visible.area) / whole.area);

  std::seed_seq seeds{c.seed, uint32_t(im_id), kBackgroundStream};
  std::mt19937 rng(seeds);
  Image8 rgb = random_background(c.width, c.height, rng);
  composite(rgb, mask, colour);
  add_noise(rgb, c.noise_amplitude, rng);
  const fs::path dir = scene_dir(c);
  write_png(dir / "rgb" / fmt::format("{:06d}.png", im_id), rgb.pixels, c.width, c.height, 3);
  write_png(dir / "mask_visib" / fmt::format("{:06d}_000000.png", im_id), mask, c.width,
            c.height, 1);
  return a;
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

std::vector<SynthAnnotation> write_synthetic_dataset(vulkan::Context& ctx, const SynthConfig& config,
                                                     const SynthProgress& progress) {
  check_numbers(config);
  check_paths(config);
  const Mesh mesh = load_mesh(config.mesh);
  const ModelShape shape = model_shape(mesh);
  check_margin(config, shape);
  const PaddedRaster padded = padded_raster(config);
  const std::vector<Pose> poses = draw_poses(config, shape, padded);

  const int batch = batch_size(ctx, config, padded);
  GpuMesh gpu_mesh(ctx, mesh);
  SynthRenderer renderer(ctx, config, padded, batch);
  const std::string ply = read_bytes(config.mesh);
  prepare_output(config);
  write_models(config, mesh, ply);

  if (progress) progress(0, config.images);
  std::vector<SynthAnnotation> annotations;
  for (int first = 0; first < config.images; first += batch) {
    const int n = std::min(batch, config.images - first);
    renderer.render(gpu_mesh, std::span(poses).subspan(first, n));
    const ImageBatchView images = renderer.images();
    const std::vector<MaskStats> whole = renderer.whole();
    for (int i = 0; i < n; ++i)
      annotations.push_back(write_image(config, padded, first + i, poses[first + i],
                                        images.mask_of(i), images.color_of(i), whole[i]));
    if (progress) progress(first + n, config.images);
  }
  // Last, so that an interrupted run leaves no scene_gt.json claiming images that are missing.
  write_scene_files(config, annotations);
  return annotations;
}

}  // namespace posefree
