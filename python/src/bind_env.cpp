// posefree._core.BatchEnv: the batched pose-refinement MDP (envs/batch_env.h) over numpy arrays.
// python/posefree/env.py wraps it as a Gymnasium-style vector environment (VectorEnv).
#include <array>
#include <memory>

#include <pybind11/stl.h>

#include "envs/batch_env.h"
#include "envs/object_meshes.h"
#include "envs/pose_noise.h"
#include "python/src/arrays.h"
#include "python/src/bindings.h"

namespace posefree::python {
namespace {

// The environment's settings from keyword arguments; a setting not given keeps EnvConfig's
// default (envs/batch_env.h), so the C++ and Python defaults are one set.
EnvConfig env_config(int num_envs, uint64_t seed, const py::kwargs& kwargs, std::string& lod,
                     InitNoiseConfig& noise, double& noise_min_scale) {
  EnvConfig c;
  c.num_envs = num_envs;
  c.seed = seed;
  for (const auto& [key, value] : kwargs) {
    const std::string k = key.cast<std::string>();
    if (k == "max_steps") c.max_steps = value.cast<int>();
    else if (k == "width") c.observation.width = value.cast<int>();
    else if (k == "height") c.observation.height = value.cast<int>();
    else if (k == "target_channel") c.observation.target_channel = parse_target_channel(value.cast<std::string>());
    else if (k == "box_coverage") c.observation.box_coverage = value.cast<bool>();
    else if (k == "target") c.target = parse_target_source(value.cast<std::string>());
    else if (k == "box") c.box = parse_box_source(value.cast<std::string>());
    else if (k == "box_jitter") c.box_jitter = value.cast<double>();
    else if (k == "action_scores") c.action_scores = parse_action_scores(value.cast<std::string>());
    else if (k == "action_scores_every") c.action_scores_every = value.cast<int>();
    else if (k == "frame_width") c.frame.width = value.cast<int>();
    else if (k == "frame_height") c.frame.height = value.cast<int>();
    else if (k == "iou_thr") c.reward.iou_thr = value.cast<double>();
    else if (k == "sigma_c") c.reward.sigma_c = value.cast<double>();
    else if (k == "sigma_g") c.reward.sigma_g = value.cast<double>();
    else if (k == "centre_difference") c.reward.centre_difference = value.cast<bool>();
    else if (k == "continuous_f") c.reward.continuous_f = value.cast<bool>();
    else if (k == "lod") lod = value.cast<std::string>();
    else if (k == "rotation_noise_deg") noise.rotation_sd_deg = value.cast<double>();
    else if (k == "translation_noise_mm") {
      const auto v = value.cast<std::array<double, 3>>();
      noise.translation_sd_mm = {v[0], v[1], v[2]};
    } else if (k == "noise_min_scale") noise_min_scale = value.cast<double>();
    else
      throw py::type_error("VectorEnv: unknown setting '" + k +
                           "' (max_steps, width, height, target_channel, box_coverage, target, box, box_jitter, "
                           "action_scores, action_scores_every, frame_width, frame_height, iou_thr, sigma_c, sigma_g, "
                           "centre_difference, continuous_f, lod, rotation_noise_deg, translation_noise_mm, "
                           "noise_min_scale)");
  }
  if (num_envs <= 0) throw py::value_error("num_envs must be positive");
  return c;
}

class Env {
 public:
  Env(std::shared_ptr<BopDataset> dataset, std::vector<int> objects, int num_envs, uint64_t seed,
      std::shared_ptr<Device> device, const py::kwargs& kwargs)
      : device_(device ? std::move(device) : default_device()), dataset_(std::move(dataset)) {
    std::string lod = "auto";
    InitNoiseConfig noise;
    double noise_min_scale = 1.0;
    const EnvConfig config = env_config(num_envs, seed, kwargs, lod, noise, noise_min_scale);
    if (objects.empty())
      for (const auto& [id, info] : dataset_->objects()) objects.push_back(id);
    std::vector<const BopAnnotation*> episodes;
    for (const BopAnnotation* a : dataset_->annotations())
      if (std::find(objects.begin(), objects.end(), a->obj_id) != objects.end()) episodes.push_back(a);
    if (episodes.empty())
      throw py::value_error(fmt::format("VectorEnv: the dataset has no annotation of objects {}", fmt::join(objects, ", ")));
    meshes_ = load_object_meshes(device_->context(), *dataset_, objects, lod,
                                 std::max(config.frame.width, config.frame.height));
    env_ = std::make_unique<BatchEnv>(device_->context(), *dataset_, meshes_,
                                      EpisodeSource::noisy_ground_truth(std::move(episodes), noise, noise_min_scale), config);
  }

  BatchEnv& env() { return *env_; }
  const BatchEnv& env() const { return *env_; }

  void reset(std::optional<uint64_t> seed) {
    py::gil_scoped_release release;
    env_->reset(seed);
  }

  void step(const py::array& actions) {
    const int b = env_->num_envs();
    if (py::isinstance<py::array_t<float>>(actions) || py::isinstance<py::array_t<double>>(actions)) {
      const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(actions);
      check_shape(a, {b, 7}, "continuous actions");
      std::vector<ContinuousAction> steps(static_cast<size_t>(b));
      for (int i = 0; i < b; ++i) {
        const double* x = a.data() + 7 * i;
        steps[size_t(i)] = {{x[0], x[1], x[2], x[3]}, {x[4], x[5], x[6]}};
      }
      py::gil_scoped_release release;
      env_->step(std::span<const ContinuousAction>(steps));
      return;
    }
    const auto a = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(actions);
    if (!a) throw py::value_error("actions must be an integer array [B, 2] or a float array [B, 7]");
    check_shape(a, {b, 2}, "discrete actions");
    std::vector<DiscreteAction> steps(static_cast<size_t>(b));
    for (int i = 0; i < b; ++i) {
      const int64_t r = a.data()[2 * i], t = a.data()[2 * i + 1];
      // Checked here, before the narrowing to int and before any episode moves.
      if (r < 0 || r >= kNumDiscreteActions || t < 0 || t >= kNumDiscreteActions)
        throw py::value_error(fmt::format("actions[{}] = ({}, {}): each index must be in [0, {})", i, r, t,
                                          kNumDiscreteActions));
      steps[size_t(i)] = {int(r), int(t)};
    }
    py::gil_scoped_release release;
    env_->step(std::span<const DiscreteAction>(steps));
  }

  // The state batch itself, [B, H, W, 8] uint8: a view of the environment's buffer that keeps
  // the environment alive; rewritten in place by every reset() and step().
  py::array observations(py::object self) const {
    const auto& o = env_->config().observation;
    const auto states = env_->observations();
    return py::array(py::dtype::of<uint8_t>(),
                     {py::ssize_t(env_->num_envs()), py::ssize_t(o.height), py::ssize_t(o.width),
                      py::ssize_t(kStateChannels)},
                     states.data(), self);
  }

  py::dict info() const {
    const auto infos = env_->infos();
    const size_t n = infos.size();
    const auto col = [&](auto value) { return column(n, [&](size_t i) { return value(infos[i]); }); };
    py::dict d;
    d["iou"] = col([](const StepInfo& s) { return s.iou; });
    d["iou_before"] = col([](const StepInfo& s) { return s.iou_before; });
    d["reward_iou"] = col([](const StepInfo& s) { return s.reward.iou_term; });
    d["reward_centre"] = col([](const StepInfo& s) { return s.reward.centre_term; });
    d["reward_goal"] = col([](const StepInfo& s) { return s.reward.goal_term; });
    d["centre_distance_px"] = col([](const StepInfo& s) { return s.centre_distance_px; });
    d["clipped"] = col([](const StepInfo& s) { return s.clipped; });
    d["steps"] = col([](const StepInfo& s) { return int32_t(s.steps); });
    d["reset"] = col([](const StepInfo& s) { return s.reset; });
    d["episode"] = col([](const StepInfo& s) { return s.episode; });
    const auto annotation = [&](size_t i) { return env_->start(int(i)).annotation; };
    d["obj_id"] = column(n, [&](size_t i) { return int32_t(annotation(i)->obj_id); });
    d["scene_id"] = column(n, [&](size_t i) { return int32_t(annotation(i)->scene_id); });
    d["im_id"] = column(n, [&](size_t i) { return int32_t(annotation(i)->im_id); });
    if (env_->config().action_scores != ActionScores::kNone) {
      const int k = action_score_count(env_->config().action_scores);
      d["action_scores"] = py::array_t<float>({py::ssize_t(n), py::ssize_t(k)}, env_->action_scores().data());
      d["action_scores_valid"] = py::array_t<bool>(py::ssize_t(n), reinterpret_cast<const bool*>(env_->action_scores_valid().data()));
    }
    return d;
  }

  py::tuple poses(bool ground_truth) const {
    std::vector<Pose> p;
    for (int i = 0; i < env_->num_envs(); ++i)
      p.push_back(ground_truth ? env_->start(i).annotation->pose : env_->pose(i));
    return to_arrays(p);
  }

 private:
  std::shared_ptr<Device> device_;  // declared first: destroyed last
  std::shared_ptr<BopDataset> dataset_;
  ObjectMeshes meshes_;
  std::unique_ptr<BatchEnv> env_;
};

}  // namespace

void bind_env(py::module_& m) {
  py::class_<Env>(m, "BatchEnv", "The C++ environment; use posefree.VectorEnv.")
      .def(py::init<std::shared_ptr<BopDataset>, std::vector<int>, int, uint64_t, std::shared_ptr<Device>,
                    const py::kwargs&>(),
           py::arg("dataset"), py::arg("objects"), py::arg("num_envs"), py::arg("seed") = 0,
           py::arg("device") = py::none())
      .def("reset", &Env::reset, py::arg("seed") = py::none())
      .def("step", &Env::step, py::arg("actions"))
      .def("observations", [](py::object self) { return self.cast<const Env&>().observations(self); })
      .def("rewards", [](const Env& e) { return py::array_t<float>(py::ssize_t(e.env().num_envs()), e.env().rewards().data()); })
      .def("terminated", [](const Env& e) {
        return py::array_t<bool>(py::ssize_t(e.env().num_envs()), reinterpret_cast<const bool*>(e.env().terminated().data()));
      })
      .def("truncated", [](const Env& e) {
        return py::array_t<bool>(py::ssize_t(e.env().num_envs()), reinterpret_cast<const bool*>(e.env().truncated().data()));
      })
      .def("info", &Env::info)
      .def("poses", [](const Env& e) { return e.poses(false); }, "(R [B, 3, 3], t [B, 3]) current poses")
      .def("ground_truth", [](const Env& e) { return e.poses(true); },
           "(R, t) of each episode's annotation: for evaluation, never for training (pose-free)")
      .def_property_readonly("num_envs", [](const Env& e) { return e.env().num_envs(); })
      .def_property_readonly("max_steps", [](const Env& e) { return e.env().config().max_steps; })
      .def_property_readonly("state_shape", [](const Env& e) {
        const auto& o = e.env().config().observation;
        return py::make_tuple(o.height, o.width, kStateChannels);
      })
      .def_property_readonly("action_scores", [](const Env& e) { return to_string(e.env().config().action_scores); });
}

}  // namespace posefree::python
