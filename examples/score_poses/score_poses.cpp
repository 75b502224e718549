// Scores pose hypotheses of a mesh against the silhouette of one pose, on the Vulkan device
// (lavapipe without a GPU), with posefree's engine: the mask IoU of each hypothesis, moved
// further and further from the target pose along the camera's x axis.
//
//   score_poses [MESH]     (default: the toy figure posefree ships)
//
// Exit status 1 where the scores are not what they must be: IoU 1 at the target pose, falling as
// the hypotheses move away.
#include <cstdio>
#include <exception>
#include <vector>

#include "engine/mesh.h"
#include "engine/pose_renderer.h"
#include "engine/vk/context.h"

int main(int argc, char** argv) try {
  using namespace posefree;
  vulkan::Context ctx;
  PoseRenderer renderer(ctx, load_mesh(argc > 1 ? argv[1] : DEFAULT_MESH), {.width = 320, .height = 240});
  const Intrinsics K{.fx = 300, .fy = 300, .cx = 160, .cy = 120};
  const double diameter = mesh_diameter(renderer.mesh());  // mm
  Pose target;
  target.t = {0, 0, 3.0 * diameter};
  renderer.set_target_pose(target, K);

  std::vector<Pose> hypotheses;
  for (int i = 0; i < 8; ++i) {
    Pose p = target;
    p.t.x += 0.05 * i * diameter;  // 5 % of the diameter per step
    hypotheses.push_back(p);
  }
  std::vector<double> iou(hypotheses.size());
  renderer.render(hypotheses, K, {.mask = false}, [&](int first, const ImageBatchView&, std::span<const MaskStats> stats) {
    for (size_t i = 0; i < stats.size(); ++i) iou[size_t(first) + i] = stats[i].iou();
  });
  std::printf("%s, %s\nshift (%% of diameter)  IoU\n", ctx.info().name.c_str(), renderer.mesh().name.c_str());
  bool ok = iou[0] > 0.999;
  for (size_t i = 0; i < iou.size(); ++i) {
    std::printf("%21d  %.3f\n", int(5 * i), iou[i]);
    if (i > 0 && iou[i] >= iou[i - 1]) ok = false;
  }
  if (!ok) std::fprintf(stderr, "score_poses: the IoUs are not 1 at the target and falling away from it\n");
  return ok ? 0 : 1;
} catch (const std::exception& e) {
  std::fprintf(stderr, "score_poses: %s\n", e.what());
  return 1;
}
