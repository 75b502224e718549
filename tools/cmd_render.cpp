// posefree render: masks, depth and colour of a list of pose hypotheses, plus mask statistics
// against a target pose.
#include <algorithm>
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "engine/image_io.h"
#include "engine/pose_renderer.h"
#include "tools/commands.h"
#include "tools/poses_file.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

struct RenderConfig {
  std::filesystem::path mesh;         // mesh file (PLY/OBJ/STL/glTF), mm
  std::filesystem::path poses;        // POSES.json
  std::filesystem::path out;          // output folder
  std::string lod = "none";           // none | auto | triangle count, for the hypotheses' masks
  std::string device;                 // Vulkan device index or name
  int batch = 256;                    // hypotheses per submission
  std::string raster = "compute";     // compute | pipeline | pipeline_layers (engine/batch_renderer.h)
  std::filesystem::path target_mask;  // a mask image (nonzero = object) instead of a target pose
};

void write_outputs(const std::filesystem::path& dir, const ImageBatchView& images, int first) {
  std::vector<uint16_t> depth_mm(images.pixels());
  for (int i = 0; i < images.count; ++i) {
    const int id = first + i;
    write_png(dir / fmt::format("mask_{:06d}.png", id), images.mask_of(i), images.width,
              images.height, 1);
    const auto depth = images.depth_of(i);
    for (size_t p = 0; p < depth.size(); ++p)
      depth_mm[p] = uint16_t(std::min(65535.0f, std::round(depth[p])));
    write_png16(dir / fmt::format("depth_{:06d}.png", id), depth_mm, images.width, images.height);
    write_png(dir / fmt::format("rgb_{:06d}.png", id), images.color_of(i), images.width,
              images.height, 3);
  }
}

nlohmann::json stats_json(const MaskStats& s) {
  nlohmann::json j{{"area", s.area},
                   {"intersection", s.intersection},
                   {"union", s.union_area},
                   {"iou", s.iou()},
                   {"centroid", nullptr},
                   {"bbox", nullptr}};
  if (s.centroid) j["centroid"] = {s.centroid->x, s.centroid->y};
  if (s.bbox) j["bbox"] = {s.bbox->x, s.bbox->y, s.bbox->width, s.bbox->height};
  return j;
}

void run_render(const RenderConfig& cfg) {
  const PosesFile poses = read_poses_file(cfg.poses);
  if (!cfg.target_mask.empty() && poses.target)
    throw std::invalid_argument("give either a target pose in " + cfg.poses.string() +
                                " or --target-mask, not both");
  if (cfg.batch <= 0) throw std::invalid_argument("--batch must be positive");
  std::filesystem::create_directories(cfg.out);
  vulkan::Context ctx({.device = cfg.device});
  PoseRenderer renderer(ctx, load_mesh(cfg.mesh),
                        {.width = poses.width, .height = poses.height, .lod = cfg.lod,
                         .max_batch = std::clamp(int(poses.hypotheses.size()), 1, cfg.batch),
                         .rasterizer = parse_rasterizer(cfg.raster)});
  if (cfg.lod != "none")
    spdlog::info("LOD: {} of {} triangles, silhouette fidelity {:.4f} (worst view {:.4f})",
                 renderer.lod().mesh.triangle_count(), renderer.mesh().triangle_count(),
                 renderer.lod().fidelity.mean_iou, renderer.lod().fidelity.min_iou);
  if (!cfg.target_mask.empty()) {
    const Image8 mask = read_image(cfg.target_mask, 1);
    if (mask.width != poses.width || mask.height != poses.height)
      throw std::invalid_argument(fmt::format("--target-mask {} is {}x{} but the poses file renders {}x{}",
                                              cfg.target_mask.string(), mask.width, mask.height,
                                              poses.width, poses.height));
    renderer.set_target_mask(mask.pixels);
  } else if (poses.target) {
    write_png(cfg.out / "target_mask.png", renderer.set_target_pose(*poses.target, poses.K), poses.width,
              poses.height, 1);
  }

  nlohmann::json stats = nlohmann::json::array();
  Progress progress("render", poses.hypotheses.size());
  renderer.render(poses.hypotheses, poses.K, {.mask = true, .depth = true, .color = true},
                  [&](int first, const ImageBatchView& images, std::span<const MaskStats> batch_stats) {
                    write_outputs(cfg.out, images, first);
                    for (const MaskStats& s : batch_stats) stats.push_back(stats_json(s));
                    progress.advance(size_t(images.count));
                  });
  progress.finish();
  if (renderer.has_target()) write_file_atomically(cfg.out / "stats.json", stats.dump(1) + "\n");
  spdlog::info("wrote {} hypotheses to {}{}", poses.hypotheses.size(), cfg.out.string(),
               renderer.has_target() ? " (with stats.json)" : "");
}

}  // namespace

void add_render_command(CLI::App& app) {
  auto cfg = std::make_shared<RenderConfig>();
  auto* cmd = app.add_subcommand(
      "render",
      "Render pose hypotheses of a mesh: DIR/mask_%06d.png (0/255), depth_%06d.png (16-bit mm), "
      "rgb_%06d.png and, with a target pose or --target-mask, stats.json (area, intersection, "
      "union, iou, centroid, bbox per hypothesis)");
  cmd->add_option("--mesh", cfg->mesh, "Mesh file (PLY, OBJ, STL, glTF/GLB), millimetres")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--poses", cfg->poses,
                  "POSES.json: {cam_K, width, height, target (optional), hypotheses: "
                  "[{cam_R_m2c, cam_t_m2c}]} in BOP naming, mm")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", cfg->out, "Output folder")->required();
  cmd->add_option("--lod", cfg->lod, "Mesh for hypothesis masks: none, auto or a triangle count")
      ->capture_default_str();
  cmd->add_option("--device", cfg->device, "Vulkan device index or name (default: POSEFREE_DEVICE, else best)");
  cmd->add_option("--batch", cfg->batch, "Hypotheses per GPU submission")->capture_default_str();
  cmd->add_option("--raster", cfg->raster, "Rasteriser: compute, pipeline (fixed-function, atlas) or pipeline_layers")
      ->capture_default_str();
  cmd->add_option("--target-mask", cfg->target_mask,
                  "Target mask image (PNG/JPEG, nonzero = object, the poses file's size) to score "
                  "the hypotheses against, instead of a target pose")
      ->check(CLI::ExistingFile);
  cmd->callback([cfg] { run_render(*cfg); });
}

}  // namespace posefree::cli
