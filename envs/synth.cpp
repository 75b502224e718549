// The generator of envs/synth.h: checks the config, draws the scenes, renders them batch by
// batch and writes each image, its masks and depth, then the scene files.
#include "envs/synth.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "engine/batch_renderer.h"
#include "engine/image_export.h"
#include "engine/image_io.h"
#include "engine/mask_reducer.h"
#include "engine/mask_stats.h"
#include "engine/mesh.h"
#include "envs/bop_writer.h"
#include "envs/synth_config.h"
#include "envs/synth_paint.h"
#include "envs/synth_scene.h"

namespace posefree {

// The pieces of the generator (envs/synth_config.h, synth_scene.h, synth_paint.h, bop_writer.h).
using namespace synth_detail;

namespace {

namespace fs = std::filesystem;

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

// ---- the images ----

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

std::vector<SynthAnnotation> write_synthetic_dataset(vulkan::Context& ctx, const SynthConfig& input,
                                                     const SynthProgress& progress) {
  const SynthConfig config = resolved(input);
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
