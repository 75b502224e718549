// posefree.Device and posefree.Renderer: pose hypotheses of one mesh rendered and scored against a
// target in batches on the GPU (engine/pose_renderer.h); numpy in, numpy out.
#include <cmath>
#include <memory>

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "engine/mesh.h"
#include "engine/pose_renderer.h"
#include "python/src/arrays.h"
#include "python/src/bindings.h"

namespace posefree::python {
namespace {

// One row of Renderer.score()'s structured array.
struct ScoreRow {
  uint32_t area, target_area, intersection, union_area;
  double iou;
  double centroid[2];  // (u, v) OpenCV pixels; NaN for an empty render
  int32_t bbox[4];     // (x, y, width, height), BOP; all -1 for an empty render
};

ScoreRow to_row(const MaskStats& s) {
  ScoreRow r{s.area, s.target_area, s.intersection, s.union_area, s.iou(), {NAN, NAN}, {-1, -1, -1, -1}};
  if (s.centroid) r.centroid[0] = s.centroid->x, r.centroid[1] = s.centroid->y;
  if (s.bbox) r.bbox[0] = s.bbox->x, r.bbox[1] = s.bbox->y, r.bbox[2] = s.bbox->width, r.bbox[3] = s.bbox->height;
  return r;
}

class Renderer {
 public:
  Renderer(const std::filesystem::path& mesh_path, int width, int height, const std::string& lod,
           std::shared_ptr<Device> device, int max_batch)
      : device_(device ? std::move(device) : default_device()),
        renderer_(device_->context(), load_mesh(mesh_path),
                  {.width = width, .height = height, .lod = lod, .max_batch = max_batch}) {}

  // target: a [H, W] mask (bool or uint8, nonzero = object) or a pose, the tuple (R [3, 3], t [3]).
  void set_target(const py::object& target, const Doubles& K) {
    if (const std::optional<Pose> pose = target_pose(target, "target")) {
      const Intrinsics k = intrinsics_from(K);
      py::gil_scoped_release release;
      renderer_.set_target_pose(*pose, k);
      return;
    }
    const auto mask = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(target);
    if (!mask) throw py::value_error("the target must be a [H, W] mask array or a pose (R, t)");
    check_shape(mask, {renderer_.height(), renderer_.width()}, "the target mask");
    renderer_.set_target_mask({mask.data(), size_t(mask.size())});
  }

  py::array score(const Doubles& R, const Doubles& t, const Doubles& K, const py::object& target) {
    const std::vector<Pose> poses = poses_from(R, t);
    const Intrinsics k = intrinsics_from(K);
    set_target(target, K);
    py::array_t<ScoreRow> out(py::ssize_t(poses.size()));
    ScoreRow* rows = out.mutable_data();
    {
      py::gil_scoped_release release;
      renderer_.render(poses, k, {.mask = false}, [&](int first, const ImageBatchView&, std::span<const MaskStats> stats) {
        for (size_t i = 0; i < stats.size(); ++i) rows[size_t(first) + i] = to_row(stats[i]);
      });
    }
    return out;
  }

  py::dict render(const Doubles& R, const Doubles& t, const Doubles& K, const std::vector<std::string>& what) {
    const std::vector<Pose> poses = poses_from(R, t);
    const Intrinsics k = intrinsics_from(K);
    ExportSelection selection{.mask = false};
    for (const std::string& w : what) {
      if (w == "mask") selection.mask = true;
      else if (w == "depth") selection.depth = true;
      else if (w == "color") selection.color = true;
      else throw py::value_error("render: what must name 'mask', 'depth' or 'color', not '" + w + "'");
    }
    const py::ssize_t n = py::ssize_t(poses.size()), h = renderer_.height(), w = renderer_.width();
    py::dict out;
    py::array_t<uint8_t> mask, color;
    py::array_t<float> depth;
    if (selection.mask) out["mask"] = mask = py::array_t<uint8_t>({n, h, w});
    if (selection.depth) out["depth"] = depth = py::array_t<float>({n, h, w});
    if (selection.color) out["color"] = color = py::array_t<uint8_t>({n, h, w, py::ssize_t(3)});
    uint8_t* mask_out = selection.mask ? mask.mutable_data() : nullptr;
    float* depth_out = selection.depth ? depth.mutable_data() : nullptr;
    uint8_t* color_out = selection.color ? color.mutable_data() : nullptr;
    renderer_.clear_target();  // images only, no reduction (score() sets its own target)
    {
      py::gil_scoped_release release;
      renderer_.render(poses, k, selection, [&](int first, const ImageBatchView& images, std::span<const MaskStats>) {
        const size_t px = images.pixels(), at = size_t(first) * px;
        if (mask_out) std::copy(images.mask.begin(), images.mask.begin() + images.count * px, mask_out + at);
        if (depth_out) std::copy(images.depth.begin(), images.depth.begin() + images.count * px, depth_out + at);
        if (color_out) std::copy(images.color.begin(), images.color.begin() + 3 * images.count * px, color_out + 3 * at);
      });
    }
    return out;
  }

  const PoseRenderer& engine() const { return renderer_; }
  std::shared_ptr<Device> device() const { return device_; }

 private:
  std::shared_ptr<Device> device_;  // first: the renderer's Vulkan objects die before it
  PoseRenderer renderer_;
};

}  // namespace

void bind_renderer(py::module_& m) {
  PYBIND11_NUMPY_DTYPE_EX(ScoreRow, area, "area", target_area, "target_area", intersection, "intersection",
                          union_area, "union", iou, "iou", centroid, "centroid", bbox, "bbox");
  py::class_<Renderer>(m, "Renderer", R"doc(
Renders and scores pose hypotheses of one mesh at width x height, N at a time in one GPU submission.

mesh_path: PLY, OBJ, STL or glTF in millimetres. lod: the hypotheses' mesh, "none", "auto" (the
coarsest that keeps the silhouette at this size) or a triangle count. device: a posefree.Device
(default: the shared default_device()). Poses are BOP's: R [N, 3, 3] (row-major rotation), t [N, 3]
in mm, object to camera; K [3, 3] the OpenCV camera.)doc")
      .def(py::init<const std::filesystem::path&, int, int, const std::string&, std::shared_ptr<Device>, int>(),
           py::arg("mesh_path"), py::arg("width"), py::arg("height"), py::arg("lod") = "auto",
           py::arg("device") = py::none(), py::arg("max_batch") = 256)
      .def("score", &Renderer::score, py::arg("R"), py::arg("t"), py::arg("K"), py::arg("target"), R"doc(
Mask statistics of every hypothesis against `target`: a [H, W] mask (nonzero = object) or a pose,
the tuple (R [3, 3], t [3]), rendered with the full mesh. Returns a structured array of N rows: area,
target_area, intersection, union (pixels), iou, centroid (u, v; NaN when the render is empty) and
bbox (x, y, width, height; -1 when empty). Only these numbers leave the GPU.)doc")
      .def("render", &Renderer::render, py::arg("R"), py::arg("t"), py::arg("K"),
           py::arg("what") = std::vector<std::string>{"mask", "depth"}, R"doc(
Images of every hypothesis, as a dict of the channels in `what`: "mask" [N, H, W] uint8 (255 inside),
"depth" [N, H, W] float32 (camera Z in mm, 0 outside), "color" [N, H, W, 3] uint8.)doc")
      .def_property_readonly("width", [](const Renderer& r) { return r.engine().width(); })
      .def_property_readonly("height", [](const Renderer& r) { return r.engine().height(); })
      .def_property_readonly("batch", [](const Renderer& r) { return r.engine().batch(); },
                             "hypotheses per submission")
      .def_property_readonly("triangles", [](const Renderer& r) { return r.engine().mesh().triangle_count(); })
      .def_property_readonly("lod_triangles", [](const Renderer& r) { return r.engine().lod().mesh.triangle_count(); })
      .def_property_readonly("lod_fidelity", [](const Renderer& r) { return r.engine().lod().fidelity.mean_iou; },
                             "mean silhouette IoU of the LOD against the full mesh (1 without one)")
      .def_property_readonly("device", &Renderer::device);
}

}  // namespace posefree::python
