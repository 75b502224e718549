#include "envs/evaluation.h"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

#include "envs/object_meshes.h"

namespace posefree {

std::vector<EstimateErrors> evaluate_estimates(const BopDataset& dataset,
                                               std::span<const EpisodeStart> estimates,
                                               const EvalConfig& config) {
  std::map<int, ModelPoints> models;
  std::vector<EstimateErrors> out;
  out.reserve(estimates.size());
  for (const EpisodeStart& e : estimates) {
    const BopAnnotation& a = *e.annotation;
    const BopObjectInfo& object = dataset.objects().at(a.obj_id);
    auto model = models.find(a.obj_id);
    if (model == models.end()) model = models.emplace(a.obj_id, ModelPoints::of(object)).first;
    const BopImage& image = dataset.image_of(a);
    if (image.width <= 0)
      throw std::invalid_argument("eval: the size of image " + std::to_string(image.im_id) + " of scene " +
                                  std::to_string(image.scene_id) + " is unknown (MSPD needs its width)");
    EstimateErrors x{.annotation = &a, .estimate = e.initial, .errors = pose_errors(model->second, e.initial, a.pose, image.K),
                     .diameter_mm = object.diameter_mm, .image_width = image.width};
    x.add_or_adds_mm = config.symmetric.count(a.obj_id) ? x.errors.adds_mm : x.errors.add_mm;
    out.push_back(x);
  }
  return out;
}

bool images_have_depth(const BopDataset& dataset, std::span<const EstimateErrors> errors) {
  return std::all_of(errors.begin(), errors.end(),
                     [&](const EstimateErrors& e) { return !dataset.image_of(*e.annotation).depth.empty(); });
}

void add_vsd_errors(vulkan::Context& ctx, const BopDataset& dataset, std::span<EstimateErrors> errors) {
  if (errors.empty()) return;
  std::vector<int> objects;
  for (const EstimateErrors& e : errors) objects.push_back(e.annotation->obj_id);
  const BopImage& first = dataset.image_of(*errors[0].annotation);
  const MeshTable table = mesh_table(load_object_meshes(ctx, dataset, objects, "none", std::max(first.width, first.height)));
  const GpuMeshTable meshes(ctx, table.meshes);
  // The estimates of each image together (one depth map read); one renderer while the size stays.
  std::map<const BopImage*, std::vector<size_t>> by_image;
  for (size_t i = 0; i < errors.size(); ++i) by_image[&dataset.image_of(*errors[i].annotation)].push_back(i);
  std::optional<VsdRenderer> renderer;
  for (const auto& [image, indices] : by_image) {
    if (!renderer || renderer->width() != image->width || renderer->height() != image->height)
      renderer.emplace(ctx, image->width, image->height);
    std::vector<VsdCase> cases;
    for (const size_t i : indices)
      cases.push_back({.mesh = table.entry.at(errors[i].annotation->obj_id), .estimate = errors[i].estimate,
                       .truth = errors[i].annotation->pose, .diameter_mm = errors[i].diameter_mm});
    const auto vsd = renderer->errors(meshes, *image, cases);
    for (size_t k = 0; k < indices.size(); ++k) errors[indices[k]].vsd = vsd[k];
  }
}

Accuracy summarize(std::span<const EstimateErrors> errors, const EvalConfig& config, int targets) {
  Accuracy a;
  a.n = int(errors.size());
  a.targets = targets < 0 ? a.n : targets;
  if (a.targets < a.n)
    throw std::invalid_argument("evaluation: " + std::to_string(a.n) + " estimates counted for " +
                                std::to_string(a.targets) + " target instances");
  if (errors.empty()) return a;
  for (const EstimateErrors& e : errors) {
    for (int k = 0; k < 3; ++k) {
      a.add[k] += e.add_or_adds_mm < kAddFractions[k] * e.diameter_mm;
      a.proj2d[k] += e.errors.proj2d_px < kProj2dPixels[k];
      a.axis_cm[k] += e.errors.axis_mm[k] / 10.0;
      a.axis_acc[k] += e.errors.axis_mm[k] < config.axis_threshold_mm;
    }
    const double angles[3] = {e.errors.angles_deg.azimuth, e.errors.angles_deg.elevation,
                              e.errors.angles_deg.in_plane};
    for (int k = 0; k < 3; ++k) {
      a.angle_deg[k] += angles[k];
      a.angle_acc[k] += angles[k] < config.angle_threshold_deg;
    }
    a.rotation_deg += e.errors.rotation_deg;
    a.translation_mm += e.errors.translation_mm;
    const double mspd_640 = e.errors.mspd_px * 640.0 / double(e.image_width);
    for (int k = 0; k < kBop19Thresholds; ++k) {
      a.ar_mssd += e.errors.mssd_mm < bop19_mssd_threshold(k) * e.diameter_mm;
      a.ar_mspd += mspd_640 < bop19_mspd_threshold_px(k);
    }
  }
  if (std::all_of(errors.begin(), errors.end(), [](const EstimateErrors& e) { return e.vsd.has_value(); })) {
    double correct = 0;
    for (const EstimateErrors& e : errors)
      for (const double error : *e.vsd)
        for (int k = 0; k < kBop19Thresholds; ++k) correct += error < bop19_vsd_tau(k);
    a.ar_vsd = correct / (double(a.targets) * kVsdTaus * kBop19Thresholds);
  }
  const double n = double(a.n);
  for (int k = 0; k < 3; ++k) {
    a.add[k] *= 100 / n, a.proj2d[k] *= 100 / n, a.axis_acc[k] *= 100 / n, a.angle_acc[k] *= 100 / n;
    a.axis_cm[k] /= n, a.angle_deg[k] /= n;
  }
  a.rotation_deg /= n;
  a.translation_mm /= n;
  a.ar_mssd /= a.targets * kBop19Thresholds, a.ar_mspd /= a.targets * kBop19Thresholds;
  a.ar = a.ar_vsd ? (*a.ar_vsd + a.ar_mssd + a.ar_mspd) / 3 : (a.ar_mssd + a.ar_mspd) / 2;
  return a;
}

AccuracyReport report(std::span<const EstimateErrors> errors, const EvalConfig& config,
                      const std::map<int, int>* targets) {
  std::map<int, std::vector<EstimateErrors>> by_object;
  if (targets)
    for (const auto& [obj_id, count] : *targets) by_object[obj_id];
  for (const EstimateErrors& e : errors) by_object[e.annotation->obj_id].push_back(e);
  AccuracyReport r;
  int all_targets = 0;
  for (const auto& [obj_id, list] : by_object) {
    const int count = targets && targets->count(obj_id) ? targets->at(obj_id) : -1;
    r.objects[obj_id] = summarize(list, config, count);
    all_targets += r.objects[obj_id].targets;
  }
  r.all = summarize(errors, config, targets ? all_targets : -1);
  return r;
}

nlohmann::json to_json(const Accuracy& a) {
  return {{"n", a.n},
          {"add_0.02d", a.add[0]}, {"add_0.05d", a.add[1]}, {"add_0.1d", a.add[2]},
          {"proj2d_2px", a.proj2d[0]}, {"proj2d_5px", a.proj2d[1]}, {"proj2d_10px", a.proj2d[2]},
          {"rotation_error_deg", a.rotation_deg}, {"translation_error_mm", a.translation_mm},
          {"x_error_cm", a.axis_cm[0]}, {"y_error_cm", a.axis_cm[1]}, {"z_error_cm", a.axis_cm[2]},
          {"azimuth_error_deg", a.angle_deg[0]}, {"elevation_error_deg", a.angle_deg[1]},
          {"inplane_error_deg", a.angle_deg[2]},
          {"x_acc", a.axis_acc[0]}, {"y_acc", a.axis_acc[1]}, {"z_acc", a.axis_acc[2]},
          {"azimuth_acc", a.angle_acc[0]}, {"elevation_acc", a.angle_acc[1]}, {"inplane_acc", a.angle_acc[2]},
          {"ar", a.ar}, {"ar_mssd", a.ar_mssd}, {"ar_mspd", a.ar_mspd}, {"ar_vsd", a.ar_vsd ? nlohmann::json(*a.ar_vsd) : nlohmann::json(nullptr)},
          {"targets", a.targets}};
}

nlohmann::json to_json(const AccuracyReport& r) {
  nlohmann::json objects = nlohmann::json::object();
  for (const auto& [obj_id, a] : r.objects) objects[std::to_string(obj_id)] = to_json(a);
  return {{"all", to_json(r.all)}, {"objects", objects}};
}

}  // namespace posefree
