// posefree._core: the C++ engine and environment for Python (python/posefree/__init__.py wraps
// it). Errors are Python exceptions: std::invalid_argument -> ValueError, other runtime errors
// (device, files, datasets) -> RuntimeError, each with the message the CLI prints.
#include <mutex>

#include "python/src/bindings.h"

namespace posefree::python {

std::shared_ptr<Device> default_device() {
  static std::mutex mutex;
  static std::weak_ptr<Device> shared;
  std::lock_guard lock(mutex);
  std::shared_ptr<Device> device = shared.lock();
  if (!device) shared = device = std::make_shared<Device>("");
  return device;
}

void bind_device(py::module_& m) {
  py::class_<Device, std::shared_ptr<Device>>(m, "Device", R"doc(
A Vulkan device. name: an index into list_devices() or part of a device's name; "" for
POSEFREE_DEVICE, else the first discrete GPU, else any (lavapipe on a machine without a GPU).)doc")
      .def(py::init<const std::string&>(), py::arg("name") = "")
      .def_property_readonly("name", [](const Device& d) { return d.info().name; })
      .def_property_readonly("type", [](const Device& d) { return d.info().type; },
                             "discrete, integrated, virtual, cpu or other")
      .def("__repr__", [](const Device& d) { return "<posefree.Device " + d.info().name + " (" + d.info().type + ")>"; });
  m.def("default_device", &default_device, "The device used when none is given (shared, made on first use).");
  m.def("list_devices", [] {
    py::list out;
    for (const auto& d : vulkan::list_devices()) out.append(py::make_tuple(d.index, d.name, d.type));
    return out;
  }, "(index, name, type) of every Vulkan device of this machine.");
}

}  // namespace posefree::python

PYBIND11_MODULE(_core, m) {
  m.doc() = "posefree's C++ engine and environment (import posefree, not this module)";
  // The library's own exceptions derive from std::runtime_error / std::invalid_argument, which
  // pybind11 turns into RuntimeError / ValueError.
  posefree::python::bind_device(m);
  posefree::python::bind_renderer(m);
  posefree::python::bind_env(m);
  posefree::python::bind_bop(m);
  posefree::python::bind_search(m);
}
