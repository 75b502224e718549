// posefree synth: a synthetic BOP-format dataset of meshes at random poses over random
// backgrounds, one object per image or scenes of several (envs/synth.h has the layout, the
// scenes, the backgrounds and how visibility is measured).
#include <chrono>
#include <optional>
#include <set>
#include <stdexcept>

#include <fmt/format.h>
#include <fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "envs/synth.h"
#include "tools/commands.h"
#include "tools/progress.h"

namespace posefree::cli {
namespace {

struct SynthOptions {
  SynthConfig config;
  std::vector<std::string> meshes;     // --mesh, repeatable
  std::vector<int> obj_ids;            // --obj-id, one per --mesh
  std::string rotations = "uniform";   // --rotations
  std::string device;                  // Vulkan device index or name
};

// The objects: --models alone, or --mesh with --obj-id (pairs in order; one mesh may leave out
// its id, and no mesh at all means the shipped figure).
void set_objects(const SynthOptions& o, SynthConfig& cfg) {
  if (!cfg.models.empty()) {
    if (!o.meshes.empty() || !o.obj_ids.empty())
      throw std::invalid_argument("synth: --models names the objects (pick some with --objects): "
                                  "give it without --mesh and --obj-id");
    return;
  }
  if (o.meshes.size() <= 1 && o.obj_ids.size() <= 1) {  // the one-object config, as always
    if (!o.meshes.empty()) cfg.mesh = o.meshes[0];
    if (!o.obj_ids.empty()) cfg.obj_id = o.obj_ids[0];
    return;
  }
  if (o.obj_ids.size() != o.meshes.size())
    throw std::invalid_argument(fmt::format(
        "synth: {} --mesh and {} --obj-id: give one --obj-id per --mesh, in the same order",
        o.meshes.size(), o.obj_ids.size()));
  for (size_t i = 0; i < o.meshes.size(); ++i) cfg.meshes.push_back({o.meshes[i], o.obj_ids[i]});
}

// --rotations uniform | DATASET_DIR[:split] (a colon followed by no '/' starts the split).
void set_rotations(const std::string& spec, SynthConfig& cfg) {
  if (spec == "uniform") return;
  const size_t colon = spec.rfind(':');
  if (colon != std::string::npos && colon > 0 && colon + 1 < spec.size() &&
      spec.find('/', colon) == std::string::npos) {
    cfg.rotations = spec.substr(0, colon);
    cfg.rotations_split = spec.substr(colon + 1);
  } else {
    cfg.rotations = spec;
  }
}

void run_synth(SynthOptions options) {
  SynthConfig& cfg = options.config;
  // The LINEMOD camera's field of view, whatever the image size (--camera replaces it).
  cfg.K = linemod_camera(cfg.width, cfg.height);
  set_objects(options, cfg);
  set_rotations(options.rotations, cfg);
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

  int hidden = 0;
  double visible = 0;
  std::set<int> objects;
  for (const SynthAnnotation& a : annotations) {
    hidden += a.visib_fract < 1;
    visible += a.visib_fract;
    objects.insert(a.obj_id);
  }
  const int images = annotations.back().im_id + 1;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  spdlog::info("wrote {} images ({} instances; objects {}) to {} in {:.1f} s; {} instances cut by "
               "the border or hidden, mean visib_fract {:.3f}; read it as split \"train\"",
               images, annotations.size(), fmt::join(objects, ", "), cfg.out.string(), seconds,
               hidden, visible / double(annotations.size()));
  if (cfg.per_image > 1 && int(annotations.size()) < cfg.per_image * images)
    spdlog::info("{} instances per image were asked for, but the object list holds only {}",
                 cfg.per_image, objects.size());
}

}  // namespace

void add_synth_command(CLI::App& app) {
  auto options = std::make_shared<SynthOptions>();
  SynthConfig& cfg = options->config;
  cfg.mesh = default_mesh_path();
  auto* cmd = app.add_subcommand(
      "synth",
      "Render meshes at random poses over random backgrounds into a BOP-format dataset, one object "
      "per image or scenes of several: DIR/camera.json, DIR/models/ (obj_XXXXXX.ply, "
      "models_info.json) and DIR/train/000001/ (rgb/, mask/, mask_visib/, scene_gt.json, "
      "scene_camera.json, scene_gt_info.json)");
  cmd->add_option("--mesh", options->meshes,
                  "Mesh file, PLY in millimetres; repeat it, each with its --obj-id, for several "
                  "objects (default: the shipped toy figure)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--obj-id", options->obj_ids, "BOP object id of each --mesh (default: 1 for one mesh)");
  cmd->add_option("--models", cfg.models,
                  "A BOP models folder (models_info.json, obj_XXXXXX.ply): its objects instead of --mesh");
  cmd->add_option("--objects", cfg.objects, "Ids of the --models objects to use, e.g. 1,5,6 (default: all)")
      ->delimiter(',');
  cmd->add_option("--per-image", cfg.per_image,
                  "Object instances per image, distinct objects (fewer when the list is shorter)")
      ->capture_default_str();
  cmd->add_option("--max-overlap", cfg.max_overlap,
                  "Most two instances' projected boxes may overlap, as a fraction of the smaller box")
      ->capture_default_str();
  cmd->add_option("--rotations", options->rotations,
                  "uniform (on SO(3)), or DATASET_DIR[:split] (default split test): each object's "
                  "ground-truth rotations there, perturbed by N(0, --rotation-spread) deg")
      ->capture_default_str();
  cmd->add_option("--rotation-spread", cfg.rotation_spread_deg,
                  "Standard deviation of the perturbation of dataset rotations (deg)")
      ->capture_default_str();
  cmd->add_option("--occluders", cfg.occluders, "Random flat shapes painted over each image")
      ->capture_default_str();
  cmd->add_flag("--lighting", cfg.lighting,
                "A random light per image (direction, ambient, diffuse, colour gain) instead of the headlight");
  cmd->add_option("--backgrounds", cfg.backgrounds,
                  "Photographs to draw the backgrounds from instead of random ones: PNG/JPEG files or folders "
                  "of them (e.g. a real dataset's training frames only); one per image, flipped at random, "
                  "resized to the image size")
      ->expected(1, -1);
  cmd->add_option("--camera", cfg.camera,
                  "A BOP camera.json: its image size and intrinsics instead of --width, --height and "
                  "the LINEMOD camera");
  cmd->add_option("--out", cfg.out, "Dataset folder (missing or empty, unless --overwrite)")->required();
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
