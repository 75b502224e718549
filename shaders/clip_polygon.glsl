// A triangle that crosses the near plane or the guard band, clipped as the CPU reference does
// (Sutherland-Hodgman in camera space) and projected: the convex polygon whose fan
// (0, v - 1, v), v = 2 .. n - 1, covers what the triangle covers. Shared by clip_triangles.comp
// and raster_large.comp, which must cut it alike. The crossing point is always interpolated
// from the kept vertex, so an edge shared by two triangles clips alike. The including shader
// declares `positions`, `indices` (the mesh table's) and includes clip_space.glsl and
// raster_fill.glsl first.

const int kMaxPolygon = 8;  // a triangle clipped by 5 planes

ScreenVertex project(vec4 K, float near_z, vec3 p) {
  const ivec2 xy = snapped_edge_coordinates(K, p);
  return ScreenVertex(int64_t(xy.x), int64_t(xy.y), near_z / p.z);
}

// Returns the polygon's vertex count (< 3: nothing to draw).
int clip_and_project(HypothesisGpu h, MeshEntryGpu mesh, uint tri, float near_z,
                     out ScreenVertex polygon[kMaxPolygon]) {
  vec3 poly[kMaxPolygon];
  vec3 next[kMaxPolygon];
  uint planes = 0u;
  for (int k = 0; k < 3; ++k) {
    const uint v = mesh.first_vertex + indices[mesh.first_index + 3u * tri + uint(k)];
    poly[k] = to_camera(h, vec3(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]));
    planes |= outcode(h.intrinsics, near_z, poly[k]);
  }
  if ((planes & kInvalid) != 0u) return 0;
  int n = 3;
  for (int k = 0; k < kPlaneCount && n >= 3; ++k) {
    if ((planes & (1u << k)) == 0u) continue;
    int m = 0;
    for (int v = 0; v < n; ++v) {
      const vec3 p = poly[v];
      const vec3 q = poly[(v + 1) % n];
      const float fp = plane_value(k, h.intrinsics, near_z, p);
      const float fq = plane_value(k, h.intrinsics, near_z, q);
      if (fp >= 0.0) next[m++] = p;
      if ((fp >= 0.0) != (fq >= 0.0))
        next[m++] = fp >= 0.0 ? p + (q - p) * (fp / (fp - fq)) : q + (p - q) * (fq / (fq - fp));
    }
    n = m;
    for (int v = 0; v < n; ++v) poly[v] = next[v];
  }
  for (int v = 0; v < n; ++v) polygon[v] = project(h.intrinsics, near_z, poly[v]);
  return n;
}
