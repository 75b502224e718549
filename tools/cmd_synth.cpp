// posefree synth: a synthetic BOP-format dataset of one mesh at random poses over random
// backgrounds (envs/synth.h has the layout, the backgrounds and how visibility is measured).
#include <chrono>
#include <optional>

#include <spdlog/spdlog.h>

#include "envs/synth.h"
#include "tools/commands.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

struct SynthOptions {
  SynthConfig config;
  std::string device;  // Vulkan device index or name
};

void run_synth(SynthOptions options) {
  SynthConfig& cfg = options.config;
  // The LINEMOD camera's field of view, whatever the image size.
  cfg.K = linemod_camera(cfg.width, cfg.height);
  const auto start = std::chrono::steady_clock::now();
  vulkan::Context ctx({.device = options.device});
  // Started by the first report, which comes once the config has passed its checks: a bad
  // config gets its error alone, and the rate counts rendering only.
  std::optional<Progress> progress;
  int reported = 0;
  const auto annotations = write_synthetic_dataset(ctx, cfg, [&](int done, int total) {
    if (!progress) progress.emplace("synth", size_t(total));
    progress->advance(size_t(done - reported));
    reported = done;
  });
  progress->finish();

  int cut = 0;
  double visible = 0;
  for (const SynthAnnotation& a : annotations) {
    cut += a.visib_fract < 1;
    visible += a.visib_fract;
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  spdlog::info("wrote {} images of object {} ({}x{}) to {} in {:.1f} s; {} cut by the border, mean "
               "visib_fract {:.3f}; read it as split \"train\"",
               annotations.size(), cfg.obj_id, cfg.width, cfg.height, cfg.out.string(), seconds, cut,
               visible / double(annotations.size()));
}

}  // namespace

void add_synth_command(CLI::App& app) {
  auto options = std::make_shared<SynthOptions>();
  SynthConfig& cfg = options->config;
  cfg.mesh = default_mesh_path();
  auto* cmd = app.add_subcommand(
      "synth",
      "Render a mesh at random poses over random backgrounds into a BOP-format dataset: "
      "DIR/camera.json, DIR/models/ (obj_XXXXXX.ply, models_info.json) and DIR/train/000001/ "
      "(rgb/, mask_visib/, scene_gt.json, scene_camera.json, scene_gt_info.json)");
  cmd->add_option("--mesh", cfg.mesh, "Mesh file, PLY in millimetres (default: the shipped toy figure)")
      ->capture_default_str()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", cfg.out, "Dataset folder (missing or empty, unless --overwrite)")->required();
  cmd->add_option("--obj-id", cfg.obj_id, "BOP object id of the mesh")->capture_default_str();
  cmd->add_option("--images", cfg.images, "Number of images")->capture_default_str();
  cmd->add_option("--width", cfg.width, "Image width; the camera is LINEMOD's field of view at this size")
      ->capture_default_str();
  cmd->add_option("--height", cfg.height, "Image height")->capture_default_str();
  cmd->add_option("--seed", cfg.seed, "Random seed: the same seed gives the same dataset")
      ->capture_default_str();
  cmd->add_flag("--overwrite", cfg.overwrite,
                "Write into a non-empty folder, replacing its camera.json, models/ and train/");
  cmd->add_option("--device", options->device,
                  "Vulkan device index or name (default: POSEFREE_DEVICE, else best)");
  cmd->callback([options] { run_synth(*options); });
}

}  // namespace posefree::cli
