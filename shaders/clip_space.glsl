// The CPU reference's projection and clipping rules (engine/cpu_raster.h), shared by
// transform_vertices.comp and raster_triangles.comp: planes linear in camera space (Z = near,
// and a +-2^20 px guard band that keeps fixed-point products inside int64), projection to edge
// coordinates x_edge = fx X / Z + cx + 0.5, snapped to 1/256 px with round-half-away-from-zero.

const float kGuardBandPx = 1048576.0;
const int kPlaneCount = 5;          // near, x >= -G, x <= G, y >= -G, y <= G
const uint kInvalid = 1u << 5;      // a non-finite vertex: its triangles are not drawn

// K = (fx, fy, cx, cy). Value >= 0 on the kept side.
float plane_value(int plane, vec4 K, float near_z, vec3 p) {
  const float xz = K.x * p.x + (K.z + 0.5) * p.z;
  const float yz = K.y * p.y + (K.w + 0.5) * p.z;
  const float gz = kGuardBandPx * p.z;
  if (plane == 0) return p.z - near_z;
  if (plane == 1) return xz + gz;
  if (plane == 2) return gz - xz;
  if (plane == 3) return yz + gz;
  return gz - yz;
}

uint outcode(vec4 K, float near_z, vec3 p) {
  if (any(isnan(p)) || any(isinf(p))) return kInvalid;
  uint code = 0u;
  for (int k = 0; k < kPlaneCount; ++k)
    if (plane_value(k, K, near_z, p) < 0.0) code |= 1u << k;
  return code;
}

int snap(float edge_coordinate) {
  const float v = edge_coordinate * 256.0;
  return v >= 0.0 ? int(v + 0.5) : int(v - 0.5);
}

// Only for points on the kept side of every plane: |x|, |y| < 2^28 fixed-point units.
ivec2 snapped_edge_coordinates(vec4 K, vec3 p) {
  return ivec2(snap((K.x * p.x / p.z + K.z) + 0.5), snap((K.y * p.y / p.z + K.w) + 0.5));
}
