// posefree.Dataset, results files and the pose metrics: the C++ readers and metrics
// (envs/bop_dataset.h, envs/bop_results.h, envs/pose_metrics.h) on numpy arrays, not a second copy.
#include <map>
#include <memory>

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "envs/bop_dataset.h"
#include "envs/bop_results.h"
#include "envs/pose_metrics.h"
#include "python/src/arrays.h"
#include "python/src/bindings.h"

namespace posefree::python {
namespace {

// The kept image (scene_id, im_id), or KeyError.
const BopImage& image_of(const BopDataset& d, int scene_id, int im_id) {
  const BopImage* image = d.find_image(scene_id, im_id);
  if (!image) throw py::key_error(fmt::format("no kept image ({}, {})", scene_id, im_id));
  return *image;
}

py::dict annotations_dict(const std::vector<const BopAnnotation*>& list) {
  const size_t n = list.size();
  std::vector<Pose> poses;
  py::array_t<int32_t> bbox({py::ssize_t(n), py::ssize_t(4)});
  auto b = bbox.mutable_unchecked<2>();
  for (size_t i = 0; i < n; ++i) {
    poses.push_back(list[i]->pose);
    const BoundingBox& v = list[i]->bbox_visib;
    b(i, 0) = v.x, b(i, 1) = v.y, b(i, 2) = v.width, b(i, 3) = v.height;
  }
  const py::tuple Rt = to_arrays(poses);
  py::dict d;
  d["scene_id"] = column(n, [&](size_t i) { return int32_t(list[i]->scene_id); });
  d["im_id"] = column(n, [&](size_t i) { return int32_t(list[i]->im_id); });
  d["obj_id"] = column(n, [&](size_t i) { return int32_t(list[i]->obj_id); });
  d["gt_index"] = column(n, [&](size_t i) { return int32_t(list[i]->gt_index); });
  d["R"] = Rt[0];
  d["t"] = Rt[1];
  d["visib_fract"] = column(n, [&](size_t i) { return double(list[i]->visib_fract); });
  d["bbox_visib"] = bbox;
  py::list mask_visib;  // file paths, "" where the dataset has none
  for (const BopAnnotation* a : list) mask_visib.append(a->mask_visib.string());
  d["mask_visib"] = mask_visib;
  return d;
}

// A results dict: scene_id, im_id, obj_id, score, R [N, 3, 3], t [N, 3] (mm), time (s, -1 unknown).
py::dict results_dict(const std::vector<BopResult>& results) {
  const size_t n = results.size();
  std::vector<Pose> poses;
  for (const BopResult& r : results) poses.push_back(r.pose);
  const py::tuple Rt = to_arrays(poses);
  py::dict d;
  d["scene_id"] = column(n, [&](size_t i) { return int32_t(results[i].scene_id); });
  d["im_id"] = column(n, [&](size_t i) { return int32_t(results[i].im_id); });
  d["obj_id"] = column(n, [&](size_t i) { return int32_t(results[i].obj_id); });
  d["score"] = column(n, [&](size_t i) { return double(results[i].score); });
  d["R"] = Rt[0];
  d["t"] = Rt[1];
  d["time"] = column(n, [&](size_t i) { return double(results[i].time_s); });
  return d;
}

std::vector<BopResult> results_from(const py::dict& d) {
  for (const char* key : {"scene_id", "im_id", "obj_id", "R", "t"})
    if (!d.contains(key)) throw py::value_error(std::string("results: no '") + key + "' array");
  const std::vector<Pose> poses = poses_from(d["R"].cast<Doubles>(), d["t"].cast<Doubles>());
  const size_t n = poses.size();
  const auto ints = [&](const char* key) {
    auto a = d[key].cast<py::array_t<int64_t, py::array::c_style | py::array::forcecast>>();
    check_shape(a, {py::ssize_t(n)}, key);
    return a;
  };
  const auto reals = [&](const char* key, double fallback) {
    if (!d.contains(key)) return std::vector<double>(n, fallback);
    auto a = d[key].cast<Doubles>();
    check_shape(a, {py::ssize_t(n)}, key);
    return std::vector<double>(a.data(), a.data() + n);
  };
  const auto scene = ints("scene_id"), image = ints("im_id"), object = ints("obj_id");
  const std::vector<double> score = reals("score", 1.0), time = reals("time", -1.0);
  std::vector<BopResult> out(n);
  for (size_t i = 0; i < n; ++i)
    out[i] = {.scene_id = int(scene.data()[i]), .im_id = int(image.data()[i]), .obj_id = int(object.data()[i]),
              .score = score[i], .pose = poses[i], .time_s = time[i]};
  return out;
}

py::dict errors_dict(const ModelPoints& model, const Doubles& R_est, const Doubles& t_est, const Doubles& R_gt,
                     const Doubles& t_gt, const Doubles& K) {
  const std::vector<Pose> est = poses_from(R_est, t_est), gt = poses_from(R_gt, t_gt);
  if (est.size() != gt.size())
    throw py::value_error(fmt::format("{} estimates but {} ground-truth poses", est.size(), gt.size()));
  const Intrinsics k = intrinsics_from(K);
  const size_t n = est.size();
  std::vector<PoseErrors> e(n);
  {
    py::gil_scoped_release release;
    for (size_t i = 0; i < n; ++i) e[i] = pose_errors(model, est[i], gt[i], k);
  }
  py::array_t<double> axis({py::ssize_t(n), py::ssize_t(3)});
  auto a = axis.mutable_unchecked<2>();
  for (size_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) a(i, c) = e[i].axis_mm[c];
  py::dict d;
  d["add_mm"] = column(n, [&](size_t i) { return double(e[i].add_mm); });
  d["adds_mm"] = column(n, [&](size_t i) { return double(e[i].adds_mm); });
  d["proj2d_px"] = column(n, [&](size_t i) { return double(e[i].proj2d_px); });
  d["mssd_mm"] = column(n, [&](size_t i) { return double(e[i].mssd_mm); });
  d["mspd_px"] = column(n, [&](size_t i) { return double(e[i].mspd_px); });
  d["rotation_deg"] = column(n, [&](size_t i) { return double(e[i].rotation_deg); });
  d["translation_mm"] = column(n, [&](size_t i) { return double(e[i].translation_mm); });
  d["axis_mm"] = axis;
  return d;
}

}  // namespace

void bind_bop(py::module_& m) {
  py::class_<BopDataset, std::shared_ptr<BopDataset>>(m, "Dataset", R"doc(
A dataset in the BOP format (models/, models_info.json, SPLIT/SCENE/scene_gt.json, ...).
objects: ids to keep (None: every object with a mesh); min_visib: keep annotations whose visible
fraction is at least this (scene_gt_info.json).)doc")
      .def(py::init([](const std::filesystem::path& root, const std::string& split, std::vector<int> objects,
                       double min_visib) {
             return std::make_shared<BopDataset>(BopDataset::open(
                 {.root = root, .split = split, .objects = std::move(objects), .min_visib_fract = min_visib}));
           }),
           py::arg("root"), py::arg("split") = "test", py::arg("objects") = std::vector<int>{},
           py::arg("min_visib") = 0.0)
      .def("annotations", [](const BopDataset& d) { return annotations_dict(d.annotations()); }, R"doc(
Every kept annotation, ordered by (scene_id, im_id, gt_index), as arrays: scene_id, im_id, obj_id,
gt_index, R [N, 3, 3], t [N, 3] (mm), visib_fract (-1 without scene_gt_info), bbox_visib [N, 4], and
mask_visib (a list of the visible-mask files, "" where there is none).)doc")
      .def("camera", [](const BopDataset& d, int scene_id, int im_id) { return to_array(image_of(d, scene_id, im_id).K); },
           py::arg("scene_id"), py::arg("im_id"), "K [3, 3] of an image")
      .def("image_path", [](const BopDataset& d, int scene_id, int im_id) { return image_of(d, scene_id, im_id).rgb; },
           py::arg("scene_id"), py::arg("im_id"))
      .def_property_readonly("objects", [](const BopDataset& d) {
             py::dict out;
             for (const auto& [id, o] : d.objects())
               out[py::int_(id)] = py::dict(py::arg("diameter_mm") = o.diameter_mm, py::arg("model") = o.model,
                                            py::arg("symmetries_discrete") = o.symmetries_discrete.size(),
                                            py::arg("symmetries_continuous") = o.symmetries_continuous.size());
             return out;
           }, "obj_id -> diameter_mm, model path and how many symmetries models_info.json lists")
      .def("model_points", [](const BopDataset& d, int obj_id) {
             const auto it = d.objects().find(obj_id);
             if (it == d.objects().end()) throw py::key_error(fmt::format("object {} is not in the dataset", obj_id));
             return std::make_shared<ModelPoints>(ModelPoints::of(it->second));
           }, py::arg("obj_id"), "The object's evaluation points and symmetries (models_eval/ when present)")
      .def("__len__", [](const BopDataset& d) { return d.annotations().size(); });

  py::class_<ModelPoints, std::shared_ptr<ModelPoints>>(m, "ModelPoints", R"doc(
An object's model points (mm) and symmetry transformations, for the pose metrics.)doc")
      .def(py::init([](const Doubles& points) {
             check_shape(points, {-1, 3}, "points");
             std::vector<glm::dvec3> p(size_t(points.shape(0)));
             for (size_t i = 0; i < p.size(); ++i) p[i] = {points.data()[3 * i], points.data()[3 * i + 1], points.data()[3 * i + 2]};
             if (p.empty()) throw py::value_error("points is empty");
             return std::make_shared<ModelPoints>(std::move(p));
           }), py::arg("points"))
      .def_property_readonly("points", [](const ModelPoints& mp) {
             py::array_t<double> a({py::ssize_t(mp.points().size()), py::ssize_t(3)});
             for (size_t i = 0; i < mp.points().size(); ++i)
               for (int c = 0; c < 3; ++c) a.mutable_at(i, c) = mp.points()[i][c];
             return a;
           })
      .def("errors", &errors_dict, py::arg("R_est"), py::arg("t_est"), py::arg("R_gt"), py::arg("t_gt"), py::arg("K"),
           R"doc(
Every error of N estimates against N ground-truth poses (BOP conventions, the numbers posefree eval
reports): add_mm, adds_mm (ADD-S), proj2d_px, mssd_mm, mspd_px (image pixels), rotation_deg,
translation_mm, axis_mm [N, 3] (|error| along camera x, y, z).)doc");

  m.def("read_results", [](const std::filesystem::path& path) { return results_dict(read_bop_results(path)); },
        py::arg("path"), R"doc(
A BOP results CSV (scene_id,im_id,obj_id,score,R,t,time) as arrays: scene_id, im_id, obj_id, score,
R [N, 3, 3], t [N, 3] (mm), time (s; -1 unknown).)doc");
  m.def("write_results", [](const std::filesystem::path& path, const py::dict& results) {
        write_bop_results(path, results_from(results));
      }, py::arg("path"), py::arg("results"), R"doc(
Writes a dict of arrays as read_results returns (score defaults to 1, time to -1) as a BOP results
CSV, atomically.)doc");
}

}  // namespace posefree::python
