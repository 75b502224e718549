// posefree.SearchRefiner: the batched mask-search refiner (envs/search_refiner.h) over numpy
// arrays, and posefree.read_image for the masks it refines against.
#include <memory>

#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "engine/image_io.h"
#include "engine/lod_fidelity.h"
#include "envs/search_refiner.h"
#include "python/src/arrays.h"
#include "python/src/bindings.h"

namespace posefree::python {
namespace {

using Bytes = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>;

class SearchRefiner {
 public:
  SearchRefiner(const std::vector<std::filesystem::path>& meshes, const std::string& lod, int frame_width,
                int frame_height, std::shared_ptr<Device> device)
      : device_(device ? std::move(device) : default_device()) {
    if (meshes.empty()) throw py::value_error("SearchRefiner: no meshes");
    config_.frame.width = frame_width;
    config_.frame.height = frame_height;
    for (const auto& path : meshes)
      meshes_.push_back(make_lod(device_->context(), load_mesh(path), lod, std::max(frame_width, frame_height)).mesh);
  }

  // Every pose refined together: mesh [N] (index into the meshes), K [N, 3, 3] or [3, 3], targets
  // a list of N [H, W] masks or (R, t) poses, R, t [N] initial poses.
  py::dict refine(const py::array_t<int64_t, py::array::c_style | py::array::forcecast>& mesh, const Doubles& K,
                  const py::list& targets, const Doubles& R, const Doubles& t, int steps, bool joint) {
    const std::vector<Pose> initial = poses_from(R, t);
    const size_t n = initial.size();
    check_shape(mesh, {py::ssize_t(n)}, "mesh");
    if (targets.size() != n) throw py::value_error(fmt::format("{} targets for {} poses", targets.size(), n));
    if (steps < 0) throw py::value_error("steps must be non-negative");
    std::vector<Intrinsics> cameras;
    if (K.ndim() == 2) {
      cameras.assign(n, intrinsics_from(K));
    } else {
      check_shape(K, {py::ssize_t(n), 3, 3}, "K");
      for (size_t i = 0; i < n; ++i) cameras.push_back(intrinsics_from(K.data() + 9 * i));
    }
    std::vector<Bytes> masks;  // kept alive for the refinement
    std::vector<SearchEpisode> episodes(n);
    for (size_t i = 0; i < n; ++i) {
      const int64_t m = mesh.data()[i];
      if (m < 0 || m >= int64_t(meshes_.size()))
        throw py::value_error(fmt::format("mesh[{}] = {}: there are {} meshes", i, m, meshes_.size()));
      episodes[i] = {.target = {.mesh = int(m), .K = cameras[i]}, .initial = initial[i]};
      const py::object target = targets[i];
      if (const std::optional<Pose> pose = target_pose(target, fmt::format("targets[{}]", i))) {
        episodes[i].target.pose = *pose;
      } else {
        masks.push_back(Bytes::ensure(target));
        const Bytes& a = masks.back();
        if (!a || a.ndim() != 2) throw py::value_error(fmt::format("targets[{}] must be a [H, W] mask or a pose", i));
        episodes[i].target.mask = {{a.data(), size_t(a.size())}, int(a.shape(1)), int(a.shape(0))};
      }
    }
    SearchConfig config = config_;
    config.steps = steps;
    config.joint = joint;
    std::vector<SearchResult> results;
    {
      py::gil_scoped_release release;
      results = refine_by_search(device_->context(), meshes_, episodes, config);
    }
    std::vector<Pose> refined;
    for (const SearchResult& r : results) refined.push_back(r.pose);
    const py::tuple Rt = to_arrays(refined);
    py::dict d;
    d["R"] = Rt[0];
    d["t"] = Rt[1];
    d["iou_initial"] = column(n, [&](size_t i) { return double(results[i].iou_initial); });
    d["iou"] = column(n, [&](size_t i) { return double(results[i].iou); });
    d["steps"] = column(n, [&](size_t i) { return int32_t(results[i].steps); });
    d["renders"] = column(n, [&](size_t i) { return int64_t(results[i].renders); });
    return d;
  }

 private:
  std::shared_ptr<Device> device_;
  std::vector<Mesh> meshes_;
  SearchConfig config_;
};

}  // namespace

void bind_search(py::module_& m) {
  py::class_<SearchRefiner>(m, "SearchRefiner", R"doc(
The batched mask-search refiner: at every step each pose takes the discrete action (of the 169 joint
or 25 single ones) whose render best overlaps its target mask, until none improves; all candidates of
all poses go to the GPU together. meshes: mesh files (mm), one per object the poses name by index.)doc")
      .def(py::init<const std::vector<std::filesystem::path>&, const std::string&, int, int, std::shared_ptr<Device>>(),
           py::arg("meshes"), py::arg("lod") = "auto", py::arg("frame_width") = ScorerConfig{}.width,
           py::arg("frame_height") = ScorerConfig{}.height, py::arg("device") = py::none())
      .def("refine", &SearchRefiner::refine, py::arg("mesh"), py::arg("K"), py::arg("targets"), py::arg("R"),
           py::arg("t"), py::arg("steps") = SearchConfig{}.steps, py::arg("joint") = SearchConfig{}.joint, R"doc(
Refines N poses: mesh [N] (index into meshes), K [3, 3] or [N, 3, 3], targets a list of N full-image
masks ([H, W], nonzero = object) or target poses (R, t), R [N, 3, 3] and t [N, 3] the initial poses.
Returns R, t (refined), iou_initial, iou (in each pose's reward frame), steps (that moved the pose)
and renders (its test-time cost).)doc");
  m.def("read_image", [](const std::filesystem::path& path, int channels) {
        const Image8 image = read_image(path, channels);
        std::vector<py::ssize_t> shape{image.height, image.width};
        if (image.channels > 1) shape.push_back(image.channels);
        py::array_t<uint8_t> a(shape);
        std::copy(image.pixels.begin(), image.pixels.end(), a.mutable_data());
        return a;
      }, py::arg("path"), py::arg("channels") = 0,
      "A PNG or JPEG as uint8 [H, W] (one channel) or [H, W, C]; channels 0 keeps the file's.");
}

}  // namespace posefree::python
