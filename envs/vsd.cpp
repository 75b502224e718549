#include "envs/vsd.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

#include "engine/image_io.h"

namespace posefree {

std::array<double, kVsdTaus> vsd_errors(DepthView test, DepthView estimate, DepthView truth, const Intrinsics& K,
                                        double diameter_mm, double delta_mm) {
  const size_t pixels = size_t(test.width) * test.height;
  for (const DepthView* d : {&estimate, &truth})
    if (d->width != test.width || d->height != test.height || d->mm.size() != pixels || test.mm.size() != pixels)
      throw std::invalid_argument(fmt::format("VSD: depth images of {}x{} and {}x{} ({} and {} values)", test.width,
                                              test.height, d->width, d->height, test.mm.size(), d->mm.size()));
  std::array<size_t, kVsdTaus> far{};  // intersection pixels whose distances differ by >= tau_k
  size_t union_count = 0, inter_count = 0;
  for (int v = 0; v < test.height; ++v) {
    const double y = (v - K.cy) / K.fy;
    for (int u = 0; u < test.width; ++u) {
      const size_t p = size_t(v) * test.width + u;
      const double x = (u - K.cx) / K.fx, scale = std::sqrt(x * x + y * y + 1.0);
      // Distances from the camera centre, as misc.depth_im_to_dist_im_fast; 0 stays 0.
      const double d_test = test.mm[p] * scale, d_est = estimate.mm[p] * scale, d_gt = truth.mm[p] * scale;
      const auto visible = [&](double d_model) { return d_model > 0 && (d_model - d_test <= delta_mm || d_test == 0); };
      const bool visib_gt = visible(d_gt);
      const bool visib_est = visible(d_est) || (visib_gt && d_est > 0);
      if (!visib_gt && !visib_est) continue;
      ++union_count;
      if (!(visib_gt && visib_est)) continue;
      ++inter_count;
      const double dist = std::abs(d_gt - d_est) / diameter_mm;
      for (int k = 0; k < kVsdTaus; ++k) far[k] += dist >= bop19_vsd_tau(k);
    }
  }
  std::array<double, kVsdTaus> errors;
  for (int k = 0; k < kVsdTaus; ++k)
    errors[k] = union_count == 0 ? 1.0 : double(far[k] + union_count - inter_count) / double(union_count);
  return errors;
}

namespace {
// Both renders of a case go in one batch; as many cases per submission as the device holds, up to 32.
int cases_per_batch(const vulkan::Context& ctx, int width, int height) {
  return std::max(1, std::min(32, BatchRenderer::max_batch_for(ctx, width, height) / 2));
}
}  // namespace

VsdRenderer::VsdRenderer(vulkan::Context& ctx, int width, int height)
    : ctx_(ctx),
      width_(width),
      height_(height),
      cases_per_batch_(cases_per_batch(ctx, width, height)),
      renderer_(ctx, {.width = width, .height = height, .max_batch = 2 * cases_per_batch_}),
      exporter_(ctx, renderer_, {.mask = false, .depth = true}) {}

std::vector<std::array<double, kVsdTaus>> VsdRenderer::errors(const GpuMeshTable& meshes, const BopImage& image,
                                                              std::span<const VsdCase> cases) {
  if (image.depth.empty())
    throw std::invalid_argument(fmt::format("VSD: scene {} image {} has no depth map (depth/{:06d}.png)",
                                            image.scene_id, image.im_id, image.im_id));
  if (image.width != width_ || image.height != height_)
    throw std::invalid_argument(fmt::format("VSD: scene {} image {} is {}x{}, this renderer {}x{}", image.scene_id,
                                            image.im_id, image.width, image.height, width_, height_));
  int width = 0, height = 0;
  const std::vector<uint16_t> raw = read_png16(image.depth, width, height);
  if (width != image.width || height != image.height)
    throw ImageError(fmt::format("{}: the depth map is {}x{}, its image {}x{}", image.depth.string(), width, height,
                                 image.width, image.height));
  std::vector<float> test_mm(raw.size());
  for (size_t p = 0; p < raw.size(); ++p) test_mm[p] = float(raw[p] * image.depth_scale);
  const DepthView test{test_mm, width, height};

  std::vector<std::array<double, kVsdTaus>> out;
  for (size_t first = 0; first < cases.size(); first += size_t(cases_per_batch_)) {
    const auto batch = cases.subspan(first, std::min(cases.size() - first, size_t(cases_per_batch_)));
    std::vector<Hypothesis> hypotheses;
    for (const VsdCase& c : batch) {
      hypotheses.push_back({c.estimate, image.K, -1, c.mesh});
      hypotheses.push_back({c.truth, image.K, -1, c.mesh});
    }
    ctx_.submit_and_wait([&](const vk::raii::CommandBuffer& cmd) {
      renderer_.record(cmd, meshes, hypotheses);
      exporter_.record(cmd);
    });
    const ImageBatchView depth = exporter_.images();
    for (size_t i = 0; i < batch.size(); ++i)
      out.push_back(vsd_errors(test, {depth.depth_of(int(2 * i)), width, height},
                               {depth.depth_of(int(2 * i + 1)), width, height}, image.K, batch[i].diameter_mm));
  }
  return out;
}

}  // namespace posefree
