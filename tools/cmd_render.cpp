// posefree render: masks, depth and colour of a list of pose hypotheses, plus mask statistics
// against a target pose.
#include <filesystem>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "engine/atomic_file.h"
#include "engine/batch_renderer.h"
#include "engine/image_export.h"
#include "engine/image_io.h"
#include "engine/lod_fidelity.h"
#include "engine/mask_reducer.h"
#include "engine/target_masks.h"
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
  if (cfg.batch <= 0) throw std::invalid_argument("--batch must be positive");
  std::filesystem::create_directories(cfg.out);
  vulkan::Context ctx({.device = cfg.device});
  const Mesh full = load_mesh(cfg.mesh);
  const LodChoice lod = make_lod(ctx, full, cfg.lod, std::max(poses.width, poses.height));
  if (cfg.lod != "none")
    spdlog::info("LOD: {} of {} triangles, silhouette fidelity {:.4f} (worst view {:.4f})",
                 lod.mesh.triangle_count(), full.triangle_count(), lod.fidelity.mean_iou,
                 lod.fidelity.min_iou);
  GpuMeshTable gpu_full(ctx, full);
  GpuMeshTable gpu_lod(ctx, lod.mesh);

  const int n = int(poses.hypotheses.size());
  const bool has_target = poses.target || !cfg.target_mask.empty();
  // As many per submission as asked, and as the device's buffer limits allow at this size.
  const int batch = std::min({cfg.batch, n, BatchRenderer::max_batch_for(ctx, poses.width, poses.height)});
  if (batch < 1)
    throw std::invalid_argument(fmt::format("{}x{} is too large for one hypothesis on this device",
                                            poses.width, poses.height));
  BatchRenderer renderer(ctx, {.width = poses.width, .height = poses.height, .max_batch = batch,
                               .rasterizer = parse_rasterizer(cfg.raster)});
  ImageExporter exporter(ctx, renderer, {.mask = true, .depth = true, .color = true});
  std::optional<TargetMasks> targets;
  if (!cfg.target_mask.empty()) {
    if (poses.target)
      throw std::invalid_argument("give either a target pose in " + cfg.poses.string() +
                                  " or --target-mask, not both");
    const Image8 mask = read_image(cfg.target_mask, 1);
    if (mask.width != poses.width || mask.height != poses.height)
      throw std::invalid_argument(fmt::format("--target-mask {} is {}x{} but the poses file renders {}x{}",
                                              cfg.target_mask.string(), mask.width, mask.height,
                                              poses.width, poses.height));
    targets.emplace(ctx, poses.width, poses.height, 1);
    targets->upload(0, mask.pixels);
  } else if (poses.target) {
    // The target is the real silhouette: always the full mesh.
    targets.emplace(ctx, poses.width, poses.height, 1);
    const Hypothesis target{*poses.target, poses.K, -1};
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, gpu_full, std::span(&target, 1));
      targets->record_store(cmd, renderer, 0);
      exporter.record(cmd);
    });
    write_png(cfg.out / "target_mask.png", exporter.images().mask_of(0), poses.width,
              poses.height, 1);
  }
  MaskReducer reducer(ctx, renderer, targets ? &*targets : nullptr);

  nlohmann::json stats = nlohmann::json::array();
  Progress progress("render", size_t(n));
  std::vector<Hypothesis> chunk;
  for (int first = 0; first < n; first += batch) {
    chunk.clear();
    for (int i = first; i < std::min(n, first + batch); ++i)
      chunk.push_back({poses.hypotheses[i], poses.K, has_target ? 0 : -1});
    ctx.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer.record(cmd, gpu_lod, chunk);
      reducer.record(cmd);
      exporter.record(cmd);
    });
    write_outputs(cfg.out, exporter.images(), first);
    if (has_target)
      for (const MaskStats& s : reducer.results()) stats.push_back(stats_json(s));
    progress.advance(chunk.size());
  }
  progress.finish();
  if (has_target) write_file_atomically(cfg.out / "stats.json", stats.dump(1) + "\n");
  spdlog::info("wrote {} hypotheses to {}{}", n, cfg.out.string(),
               has_target ? " (with stats.json)" : "");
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
