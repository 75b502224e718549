#include "engine/gpu_records.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace posefree {

void check_hypothesis(const Hypothesis& h, const GpuMeshTable& meshes, size_t index) {
  const std::string which = "render: hypothesis " + std::to_string(index);
  if (!is_valid_pose(h.pose))
    throw std::invalid_argument(which + " has an invalid pose (non-finite values or R not a rotation)");
  if (!(h.K.fx > 0 && h.K.fy > 0 && std::isfinite(h.K.fx) && std::isfinite(h.K.fy) &&
        std::isfinite(h.K.cx) && std::isfinite(h.K.cy)))
    throw std::invalid_argument(which + " has invalid intrinsics (fx, fy must be positive and finite)");
  if (h.target < -1)
    throw std::invalid_argument(which + " has target index " + std::to_string(h.target) + " (use -1 for none)");
  if (h.mesh < 0 || size_t(h.mesh) >= meshes.size())
    throw std::invalid_argument(which + " names mesh " + std::to_string(h.mesh) + " but the mesh table '" +
                                meshes.name() + "' holds " + std::to_string(meshes.size()) +
                                (meshes.size() == 1 ? " mesh" : " meshes") + " (valid: 0 to " +
                                std::to_string(meshes.size() - 1) + ")");
  if (!std::isfinite(float(h.pose.t.x)) || !std::isfinite(float(h.pose.t.y)) ||
      !std::isfinite(float(h.pose.t.z)) || !std::isfinite(float(h.K.fx)) ||
      !std::isfinite(float(h.K.fy)) || !std::isfinite(float(h.K.cx)) || !std::isfinite(float(h.K.cy)))
    throw std::invalid_argument(which + " has a translation or intrinsics beyond float range");
}

gpu::HypothesisGpu to_gpu(const Hypothesis& h, glm::ivec2 tile) {
  const glm::dmat3& R = h.pose.R;  // GLM: R[column][row]
  gpu::HypothesisGpu g{};
  g.pose_row0 = glm::vec4(R[0][0], R[1][0], R[2][0], h.pose.t.x);
  g.pose_row1 = glm::vec4(R[0][1], R[1][1], R[2][1], h.pose.t.y);
  g.pose_row2 = glm::vec4(R[0][2], R[1][2], R[2][2], h.pose.t.z);
  g.intrinsics = glm::vec4(h.K.fx, h.K.fy, h.K.cx, h.K.cy);
  g.tile = glm::ivec4(tile.x, tile.y, h.mesh, h.target);
  return g;
}

MaskStats from_gpu(const gpu::MaskStatsGpu& g) {
  MaskStats s;
  s.area = g.area;
  s.target_area = g.target_area;
  s.intersection = g.intersection;
  s.union_area = g.union_area;
  if (g.area > 0) {
    s.centroid = glm::dvec2(double(g.sum_x) / g.area, double(g.sum_y) / g.area);
    s.bbox = BoundingBox{int(g.min_x), int(g.min_y), int(g.max_x - g.min_x + 1),
                         int(g.max_y - g.min_y + 1)};
  }
  return s;
}

}  // namespace posefree
