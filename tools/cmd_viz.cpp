// posefree viz: pictures of pose estimates on a BOP dataset's images: each estimate's contour
// (refined; initial and ground truth when asked) drawn on the observed image, its mask tinted
// on it, and a grid of the contour pictures. Masks are rendered on the GPU at full image size,
// one mesh per submission; the drawing is tools/overlay.h.
#include <algorithm>
#include <array>
#include <charconv>
#include <chrono>
#include <filesystem>
#include <map>
#include <memory>
#include <set>
#include <tuple>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "engine/batch_renderer.h"
#include "engine/image_export.h"
#include "engine/image_io.h"
#include "engine/mesh.h"
#include "envs/bop_dataset.h"
#include "envs/bop_results.h"
#include "tools/commands.h"
#include "tools/overlay.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

namespace fs = std::filesystem;

struct VizOptions {
  fs::path dataset;
  std::string split = "test";
  fs::path results, init, out;
  int frames = 8;
  std::vector<std::string> images;  // SCENE:IM
  std::vector<int> objects;
  int grid_columns = 4;
  int thumb_width = 320;
  bool gt = false;
  std::string device;
};

// What a mask stands for. Also the drawing order, bottom first: the refined contour, the one
// being judged, is never hidden by another.
enum Layer { kGt, kInit, kRefined, kLayers };
constexpr std::array<Rgb, kLayers> kColour = {Rgb{40, 120, 255}, Rgb{255, 0, 0}, Rgb{0, 255, 0}};
constexpr int kThickness = 2;  // tools/overlay.h: the 1-px contour and one pixel all round
constexpr double kTint = 0.4;

using ImageKey = std::pair<int, int>;                // scene_id, im_id
using InstanceKey = std::tuple<int, int, int>;       // scene_id, im_id, obj_id

// One chosen image and what is drawn on it, per layer: the union of its objects' 1-px contours
// (thickening the union is the union of the thickened contours, so one draw does) and the union
// of their masks. Empty until a mask of the layer arrives.
struct Frame {
  const BopImage* image = nullptr;
  int estimates = 0;
  std::array<std::vector<uint8_t>, kLayers> contours, masks;
};

// One mask to render, and where it goes.
struct Job {
  Pose pose;
  size_t frame = 0;
  Layer layer = kRefined;
};

ImageKey parse_image(const std::string& text) {
  const auto colon = text.find(':');
  ImageKey key{-1, -1};
  const char* end = text.data() + text.size();
  const auto scene = std::from_chars(text.data(), text.data() + std::min(colon, text.size()), key.first);
  if (colon != std::string::npos) {
    const auto im = std::from_chars(text.data() + colon + 1, end, key.second);
    if (scene.ec == std::errc() && scene.ptr == text.data() + colon && im.ec == std::errc() &&
        im.ptr == end && key.first >= 0 && key.second >= 0)
      return key;
  }
  throw std::invalid_argument("viz: --images entry '" + text + "' is not SCENE:IM (e.g. 2:3)");
}

void add_mask(Frame& frame, Layer layer, std::span<const uint8_t> mask) {
  const int w = frame.image->width, h = frame.image->height;
  auto& contours = frame.contours[layer];
  auto& masks = frame.masks[layer];
  if (contours.empty()) contours.assign(mask.size(), 0), masks.assign(mask.size(), 0);
  const std::vector<uint8_t> contour = mask_contour(mask, w, h);
  for (size_t i = 0; i < mask.size(); ++i) {
    contours[i] |= contour[i];
    masks[i] |= mask[i];
  }
}

// Renders every job's mask at its frame's full image size into the frames' layers: one renderer
// per image size, one mesh per submission, as many masks a submission as the device holds.
void render_masks(const VizOptions& o, const BopDataset& dataset, std::vector<Frame>& frames,
                  const std::map<ImageKey, std::map<int, std::vector<Job>>>& jobs, size_t total) {
  vulkan::Context ctx({.device = o.device});
  Progress progress("viz: masks", total);
  for (const auto& [size, by_object] : jobs) {
    const auto [width, height] = size;
    size_t most = 0;
    for (const auto& [obj_id, list] : by_object) most = std::max(most, list.size());
    const int batch = std::min(int(most), BatchRenderer::max_batch_for(ctx, width, height));
    if (batch < 1)
      throw std::invalid_argument(fmt::format("viz: {}x{} images are too large to render on {}", width,
                                              height, ctx.info().name));
    // The renderer and the exporter rebind a mesh's buffers only when its address changes, so
    // every mesh lives as long as they do: a freed one's successor could take its address.
    std::vector<std::unique_ptr<GpuMeshTable>> meshes;
    BatchRenderer renderer(ctx, {.width = width, .height = height, .max_batch = batch});
    ImageExporter exporter(ctx, renderer, {.mask = true});
    std::vector<Hypothesis> chunk;
    for (const auto& [obj_id, list] : by_object) {
      const GpuMeshTable& mesh = *meshes.emplace_back(
          std::make_unique<GpuMeshTable>(ctx, load_mesh(dataset.objects().at(obj_id).model)));
      for (size_t first = 0; first < list.size(); first += size_t(batch)) {
        const size_t n = std::min(size_t(batch), list.size() - first);
        chunk.clear();
        for (size_t i = 0; i < n; ++i)
          chunk.push_back({list[first + i].pose, frames[list[first + i].frame].image->K});
        ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
          renderer.record(cmd, mesh, chunk);
          exporter.record(cmd);
        });
        const ImageBatchView view = exporter.images();
        for (size_t i = 0; i < n; ++i)
          add_mask(frames[list[first + i].frame], list[first + i].layer, view.mask_of(int(i)));
        progress.advance(n);
      }
    }
  }
  progress.finish();
}

void run_viz(const VizOptions& o) {
  if (o.frames <= 0) throw std::invalid_argument(fmt::format("viz: --frames {} is not positive", o.frames));
  if (o.grid_columns <= 0)
    throw std::invalid_argument(fmt::format("viz: --grid-columns {} is not positive", o.grid_columns));
  if (o.thumb_width <= 0)
    throw std::invalid_argument(fmt::format("viz: --thumb-width {} is not positive", o.thumb_width));
  const auto start = std::chrono::steady_clock::now();

  // Opened without the object filter, so that an image stays even when its ground truth lacks
  // the estimated object (a false detection is still worth a picture); --objects filters the
  // estimates instead.
  const BopDataset dataset = BopDataset::open({.root = o.dataset, .split = o.split});
  const std::string where = fmt::format("{} split '{}'", o.dataset.string(), o.split);
  const std::set<int> wanted(o.objects.begin(), o.objects.end());
  const auto keep = [&](int obj_id) { return wanted.empty() || wanted.contains(obj_id); };
  const std::string for_objects = wanted.empty() ? "" : fmt::format(" for objects {}", fmt::join(wanted, ","));

  std::vector<BopResult> results;
  for (const BopResult& r : read_bop_results(o.results))
    if (keep(r.obj_id)) results.push_back(r);
  if (results.empty()) throw std::invalid_argument(fmt::format("viz: {} holds no estimate{}", o.results.string(), for_objects));
  std::string meshes;
  for (const auto& [id, info] : dataset.objects()) meshes += (meshes.empty() ? "" : " ") + std::to_string(id);
  std::map<ImageKey, std::vector<const BopResult*>> estimates;  // sorted by scene, then image
  for (const BopResult& r : results) {
    if (!dataset.find_image(r.scene_id, r.im_id))
      throw std::invalid_argument(fmt::format("viz: {}:{}: scene {} image {} (object {}) is not an image of {}",
                                              o.results.string(), r.line, r.scene_id, r.im_id, r.obj_id, where));
    if (!dataset.objects().contains(r.obj_id))
      throw std::invalid_argument(fmt::format("viz: {}:{}: object {} has no mesh in {} (objects with one: {})",
                                              o.results.string(), r.line, r.obj_id,
                                              (o.dataset / "models").string(), meshes.empty() ? "none" : meshes));
    estimates[{r.scene_id, r.im_id}].push_back(&r);
  }

  // The k-th initial pose of an (image, object) goes with its k-th refined one: a refiner keeps
  // its input's order, and in LM-O every object appears at most once an image anyway.
  std::map<InstanceKey, std::vector<Pose>> initial;
  if (!o.init.empty())
    for (const BopResult& r : read_bop_results(o.init))
      if (keep(r.obj_id)) initial[{r.scene_id, r.im_id, r.obj_id}].push_back(r.pose);

  std::vector<ImageKey> chosen;
  if (!o.images.empty()) {
    for (const std::string& text : o.images) {
      const ImageKey key = parse_image(text);
      if (!dataset.find_image(key.first, key.second))
        throw std::invalid_argument(fmt::format("viz: --images {}: scene {} image {} is not an image of {}",
                                                text, key.first, key.second, where));
      if (!estimates.contains(key))
        throw std::invalid_argument(fmt::format("viz: --images {}: {} has no estimate of scene {} image {}{}",
                                                text, o.results.string(), key.first, key.second, for_objects));
      if (std::find(chosen.begin(), chosen.end(), key) == chosen.end()) chosen.push_back(key);
    }
  } else {
    for (const auto& [key, list] : estimates) {
      if (int(chosen.size()) == o.frames) break;
      chosen.push_back(key);
    }
  }

  std::vector<Frame> frames;
  std::map<ImageKey, std::map<int, std::vector<Job>>> jobs;  // by image size, then object
  std::map<InstanceKey, size_t> used;
  size_t total = 0, without_init = 0;
  const auto add_job = [&](int obj_id, const Pose& pose, Layer layer) {
    const BopImage& im = *frames.back().image;
    jobs[{im.width, im.height}][obj_id].push_back({pose, frames.size() - 1, layer});
    ++total;
  };
  for (const ImageKey& key : chosen) {
    frames.push_back({.image = dataset.find_image(key.first, key.second)});
    std::set<int> objects;
    for (const BopResult* r : estimates.at(key)) {
      add_job(r->obj_id, r->pose, kRefined);
      ++frames.back().estimates;
      objects.insert(r->obj_id);
      if (o.init.empty()) continue;
      const InstanceKey instance{r->scene_id, r->im_id, r->obj_id};
      const auto it = initial.find(instance);
      size_t& k = used[instance];
      if (it != initial.end() && k < it->second.size())
        add_job(r->obj_id, it->second[k++], kInit);
      else
        ++without_init;
    }
    // The ground truth of the objects estimated here, every instance of them.
    if (o.gt)
      for (const BopAnnotation& a : dataset.find_image(key.first, key.second)->annotations)
        if (objects.contains(a.obj_id)) add_job(a.obj_id, a.pose, kGt);
  }
  spdlog::info("viz: {} images, {} estimates{}; colours: green = refined ({}){}{}", frames.size(),
               results.size(), for_objects, o.results.string(),
               o.init.empty() ? "" : fmt::format(", red = initial ({})", o.init.string()),
               o.gt ? ", blue = ground truth" : "");
  if (without_init > 0)
    spdlog::warn("viz: {} of the drawn estimates have no initial pose in {} (matched by scene, image "
                 "and object): drawn without one", without_init, o.init.string());

  render_masks(o, dataset, frames, jobs, total);

  fs::create_directories(o.out);
  std::vector<Image8> thumbs;
  for (Frame& f : frames) {
    const BopImage& im = *f.image;
    Image8 rgb = read_image(im.rgb, 3);
    if (rgb.width != im.width || rgb.height != im.height)
      throw std::invalid_argument(fmt::format("viz: {} is {}x{}, but the dataset's camera says {}x{}",
                                              im.rgb.string(), rgb.width, rgb.height, im.width, im.height));
    Image8 contours = rgb;
    for (int layer = 0; layer < kLayers; ++layer)
      if (!f.contours[layer].empty()) draw_lines(contours, f.contours[layer], kColour[layer], kThickness);
    // Refined green; initial red only where no refined mask covers, so overlaps stay readable.
    Image8 tinted = std::move(rgb);
    tint_mask(tinted, f.masks[kRefined], kColour[kRefined], kTint);
    if (!f.masks[kInit].empty()) {
      std::vector<uint8_t> only_init = f.masks[kInit];
      for (size_t i = 0; i < only_init.size(); ++i) only_init[i] &= f.masks[kRefined][i] ? 0 : 0xff;
      tint_mask(tinted, only_init, kColour[kInit], kTint);
    }
    const std::string stem = fmt::format("{:06d}_{:06d}.png", im.scene_id, im.im_id);
    write_png(o.out / ("contour_" + stem), contours.pixels, contours.width, contours.height, 3);
    write_png(o.out / ("mask_" + stem), tinted.pixels, tinted.width, tinted.height, 3);
    spdlog::info("scene {} image {}: {} estimates -> {}, {}", im.scene_id, im.im_id, f.estimates,
                 (o.out / ("contour_" + stem)).string(), (o.out / ("mask_" + stem)).string());
    thumbs.push_back(resize_to_width(contours, o.thumb_width));
    f.contours = {};  // the layers of drawn frames are no longer needed
    f.masks = {};
  }
  const Image8 sheet = grid(thumbs, o.grid_columns);
  const fs::path sheet_path = o.out / "contours_grid.png";
  write_png(sheet_path, sheet.pixels, sheet.width, sheet.height, 3);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  spdlog::info("viz: wrote {} contour pictures, {} mask overlays and {} ({}x{}) in {:.1f} s",
               frames.size(), frames.size(), sheet_path.string(), sheet.width, sheet.height, seconds);
}

}  // namespace

void add_viz_command(CLI::App& app) {
  auto o = std::make_shared<VizOptions>();
  auto* cmd = app.add_subcommand(
      "viz",
      "Pictures of pose estimates: OUT/contour_SSSSSS_IIIIII.png (the observed image with each "
      "estimate's contour: green refined, red initial with --init, blue ground truth with --gt), "
      "OUT/mask_SSSSSS_IIIIII.png (refined masks tinted green, initial-only areas red, 40%) and "
      "OUT/contours_grid.png (the contour pictures, downscaled, in a grid)");
  cmd->add_option("--dataset", o->dataset, "BOP dataset folder (models/, SPLIT/)")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--split", o->split, "Split folder under the dataset")->capture_default_str();
  cmd->add_option("--results", o->results, "Refined poses: BOP results CSV")->required()->check(CLI::ExistingFile);
  cmd->add_option("--init", o->init,
                  "Initial poses: BOP results CSV, matched to the refined ones by scene, image and object")
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", o->out, "Output folder (created if missing; files in it are replaced)")->required();
  auto* frames = cmd->add_option("--frames", o->frames,
                                 "Number of images: the first ones, by scene and image id, that have an estimate")
                     ->capture_default_str();
  cmd->add_option("--images", o->images, "Images to draw instead, as SCENE:IM,... (e.g. 2:3,2:8)")
      ->delimiter(',')
      ->excludes(frames);
  cmd->add_option("--objects", o->objects, "Object ids to draw (default: every estimated object)")->delimiter(',');
  cmd->add_flag("--gt", o->gt, "Also draw the ground-truth contours of the estimated objects, in blue (default: off)");
  cmd->add_option("--grid-columns", o->grid_columns, "Pictures per row of contours_grid.png")->capture_default_str();
  cmd->add_option("--thumb-width", o->thumb_width, "Width of each picture in contours_grid.png (aspect kept)")
      ->capture_default_str();
  cmd->add_option("--device", o->device, "Vulkan device index or name (default: POSEFREE_DEVICE, else best)");
  cmd->callback([o] { run_viz(*o); });
}

}  // namespace posefree::cli
