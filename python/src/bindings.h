// The pieces of the posefree._core module, one file each, and the Vulkan device they share.
#pragma once

#include <memory>
#include <string>

#include <pybind11/pybind11.h>

#include "engine/vk/context.h"

namespace posefree::python {

namespace py = pybind11;

// A Vulkan device as Python holds it: every Renderer and VectorEnv keeps a reference to the device
// it was made on, so a device outlives whatever draws on it, in whatever order Python deletes them.
class Device {
 public:
  explicit Device(const std::string& name) : context_({.device = name}) {}
  vulkan::Context& context() { return context_; }
  const vulkan::DeviceInfo& info() const { return context_.info(); }

 private:
  vulkan::Context context_;
};

// The device of Renderers and VectorEnvs made without one: created on first use (POSEFREE_DEVICE,
// else the best device) and kept while anything holds it.
std::shared_ptr<Device> default_device();

void bind_device(py::module_& m);
void bind_renderer(py::module_& m);
void bind_env(py::module_& m);
void bind_bop(py::module_& m);
void bind_search(py::module_& m);

}  // namespace posefree::python
