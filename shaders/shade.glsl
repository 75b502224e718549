// The colour of a hypothesis' visible triangle at a pixel: vertex colour times texture, times
// ambient + diffuse x lambert (two lights, see lambert()). One implementation for every pass that
// shades (export_images.comp, compose_state.comp), so their colours are the same bytes.
//
// The includer defines SHADE_FIRST_BINDING; this file declares the mesh table's attribute
// bindings from there, in the order engine/mesh_shading.h binds them. Needs gpu_layouts.h and
// raster_common.glsl (to_camera) before it. The passes that shade cover their raster in blocks
// (kShadeBlock, gpu_layouts.h).

// Texel buffers (engine/mesh_shading.h says why): the mesh table's shading vertices, three RGBA32F
// texels per vertex, (position, u), (normal, v), (colour, 0) (GpuMeshTable::shading_vertices()),
// and its triangles, one RGBA32UI texel each (GpuMeshTable).
layout(set = 0, binding = SHADE_FIRST_BINDING + 0) uniform samplerBuffer shading_vertices;
layout(set = 0, binding = SHADE_FIRST_BINDING + 1) uniform usamplerBuffer triangles;  // (i0, i1, i2, 0)
layout(set = 0, binding = SHADE_FIRST_BINDING + 2) uniform sampler2DArray albedo_texture;
layout(std430, set = 0, binding = SHADE_FIRST_BINDING + 3) readonly buffer Meshes { MeshEntryGpu meshes[]; };

// Specialisation constant 0 of every pass that shades: whether the mesh table bound holds a
// textured mesh (GpuMeshTable::textured()). Without one the texture sample is not compiled in:
// llvmpipe would run it for every pixel whatever MeshEntryGpu::textured says (docs/engine.md,
// "Fewer fetches, and specialisation constants").
layout(constant_id = 0) const bool kTableTextured = true;

// Texel k (0: position and u, 1: normal and v, 2: colour) of vertex v.
vec4 vertex_texel(int v, int k) { return texelFetch(shading_vertices, 3 * v + k); }

// The diffuse factor at a surface point (camera frame) of normal `normal`. The headlight
// (light.xyz zero, the default): a light at the camera, two-sided, |n . v| with v towards the
// camera. A directional light towards light.xyz: the normal of the side the camera sees, and
// n . l clamped at 0, so that a side turned away from the light gets the ambient term alone.
float lambert(vec3 normal, vec3 surface, vec3 light) {
  const vec3 view = normalize(-surface);
  if (light == vec3(0.0)) return abs(dot(normal, view));
  const vec3 seen = dot(normal, view) < 0.0 ? -normal : normal;
  return max(dot(seen, light), 0.0);
}

// Shading of `triangle` (of `mesh`) at pixel (x, y) under ambient + diffuse x lambert(light):
// the camera ray through the pixel centre meets the triangle's plane; barycentrics there
// interpolate the vertex attributes (perspective-correct, and valid for triangles the
// rasteriser clipped). Returns RGB bytes (0-255).
uvec3 shade(HypothesisGpu h, MeshEntryGpu mesh, uint triangle, uint x, uint y, float ambient,
            float diffuse, vec3 light) {
  const ivec3 v = int(mesh.first_vertex) + ivec3(texelFetch(triangles, int(mesh.first_index / 3u + triangle)).xyz);
  const vec4 a0 = vertex_texel(v.x, 0), a1 = vertex_texel(v.y, 0), a2 = vertex_texel(v.z, 0);
  const vec4 b0 = vertex_texel(v.x, 1), b1 = vertex_texel(v.y, 1), b2 = vertex_texel(v.z, 1);
  const vec3 p0 = to_camera(h, a0.xyz), p1 = to_camera(h, a1.xyz), p2 = to_camera(h, a2.xyz);
  const vec3 ray = vec3((float(x) - h.intrinsics.z) / h.intrinsics.x, (float(y) - h.intrinsics.w) / h.intrinsics.y, 1.0);
  const vec3 e1 = p1 - p0, e2 = p2 - p0;
  const vec3 n = cross(e1, e2);
  const float denom = dot(n, ray);
  vec3 bary = vec3(1.0 / 3.0);
  if (abs(denom) > 1e-12 * length(n) * length(ray)) {
    const vec3 hit = ray * (dot(n, p0) / denom);
    const float nn = dot(n, n);
    const float b1 = dot(cross(hit - p0, e2), n) / nn;
    const float b2 = dot(cross(e1, hit - p0), n) / nn;
    bary = clamp(vec3(1.0 - b1 - b2, b1, b2), 0.0, 1.0);
    bary /= max(bary.x + bary.y + bary.z, 1e-12);
  }
  const mat3 R = transpose(mat3(h.pose_row0.xyz, h.pose_row1.xyz, h.pose_row2.xyz));
  const vec3 normal = normalize(R * (bary.x * b0.xyz + bary.y * b1.xyz + bary.z * b2.xyz));
  vec3 albedo = bary.x * vertex_texel(v.x, 2).rgb + bary.y * vertex_texel(v.y, 2).rgb +
                bary.z * vertex_texel(v.z, 2).rgb;
  if (kTableTextured && mesh.textured != 0u) {
    const vec2 uv = bary.x * vec2(a0.w, b0.w) + bary.y * vec2(a1.w, b1.w) + bary.z * vec2(a2.w, b2.w);
    albedo *= textureLod(albedo_texture, vec3(uv, float(mesh.texture_layer)), 0.0).rgb;
  }
  const vec3 surface = bary.x * p0 + bary.y * p1 + bary.z * p2;
  const vec3 color = albedo * (ambient + diffuse * lambert(normal, surface, light));
  return uvec3(round(clamp(color, 0.0, 1.0) * 255.0));
}
