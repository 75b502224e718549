// Resolves the visibility buffer of a batch into contiguous, hypothesis-major host-visible
// buffers in one dispatch, for callers that need the images themselves (state crops, files,
// tests). On lavapipe that memory is host memory, so the views below are the device's own bytes.
#pragma once

#include <span>
#include <stdexcept>
#include <string>

#include "engine/batch_renderer.h"
#include "engine/mesh_shading.h"

namespace posefree {

struct ExportSelection {
  bool mask = true;    // [N][H][W] bytes, 255 inside, 0 outside
  bool depth = false;  // [N][H][W] float camera Z in mm, 0 outside the mask
  bool color = false;  // [N][H][W][3] RGB bytes: vertex colour x texture, shaded under an
                       // ExportLighting (each hypothesis its own mesh's attributes and texture
                       // layer)
};

// The light of the colour channel: colour = albedo x (ambient + diffuse x lambert), clamped to 1.
// The default is the headlight every render has always had: a light at the camera, lambert =
// |n . v| with v from the surface towards the camera (two-sided). A non-zero `to_light` makes it
// a directional light instead: lambert = max(n . to_light, 0) with n the normal of the side the
// camera sees, so that surfaces turned away from the light keep the ambient term alone.
struct ExportLighting {
  glm::vec3 to_light{0.0f};  // unit direction towards the light, camera frame; zero: headlight
  float ambient = 0.35f;
  float diffuse = 0.65f;
};

// Views of the last exported batch; valid until the next export.
struct ImageBatchView {
  int count = 0, width = 0, height = 0;
  std::span<const uint8_t> mask;
  std::span<const float> depth;
  std::span<const uint8_t> color;

  size_t pixels() const { return size_t(width) * height; }
  // Image i of the batch; throws std::out_of_range for a bad i or a channel not exported.
  std::span<const uint8_t> mask_of(int i) const { return slice(mask, i, 1); }
  std::span<const float> depth_of(int i) const { return slice(depth, i, 1); }
  std::span<const uint8_t> color_of(int i) const { return slice(color, i, 3); }

 private:
  template <typename T>
  std::span<const T> slice(std::span<const T> all, int i, size_t channels) const {
    const size_t n = channels * pixels();
    if (i < 0 || i >= count || all.size() < (size_t(i) + 1) * n)
      throw std::out_of_range("image batch: no image " + std::to_string(i) + " in this channel (" +
                              std::to_string(count) + " exported)");
    return all.subspan(size_t(i) * n, n);
  }
};

class ImageExporter {
 public:
  ImageExporter(vulkan::Context& ctx, const BatchRenderer& renderer, const ExportSelection& what);
  // Masks only, written into `destination` (e.g. the target-mask set) at slot first_slot + i.
  ImageExporter(vulkan::Context& ctx, const BatchRenderer& renderer,
                const vulkan::Buffer& destination);

  // Records the export of the renderer's last batch (after its record(), same submission),
  // into slots first_slot + i of the output, its colour shaded under `lighting`.
  void record(const vk::raii::CommandBuffer& cmd, int first_slot = 0,
              const ExportLighting& lighting = {});
  // The same for hypotheses first .. first + count - 1 of the batch alone (into slots
  // first_slot + first ...), so that each range of one batch can have its own light: record
  // every range of the batch, in one submission, before reading images(). Throws
  // std::out_of_range for a range outside the batch.
  void record_range(const vk::raii::CommandBuffer& cmd, int first, int count,
                    const ExportLighting& lighting, int first_slot = 0);
  // The exported images; call after the submission has completed.
  ImageBatchView images() const;
  vk::DeviceSize memory_bytes() const;

 private:
  void bind_common(vulkan::Context& ctx);

  const BatchRenderer& renderer_;
  ExportSelection what_;
  int count_ = 0;
  vulkan::Buffer mask_, depth_, color_, unused_;
  vulkan::ComputeKernel kernel_;
  MeshShadingBindings shading_;
};

}  // namespace posefree
