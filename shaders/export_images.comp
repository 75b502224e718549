#version 460
// Resolves the visibility buffer into contiguous, hypothesis-major batch buffers
// ([N][H][W] mask bytes, [N][H][W] camera-Z depth in mm, [N][H][W][3] RGB bytes), so a caller
// sees the whole batch as one array. Colour is shaded here from the visible triangle: vertex
// colour times texture, times ambient + diffuse x lambert (see lambert() for the two lights).
// Image n goes to slot first_slot + n, which also lets a render of target poses write straight
// into the target set. A dispatch covers hypotheses first .. first + count - 1 of the batch, so
// that several dispatches of one batch can each shade theirs under their own light.
// Each hypothesis reads the attributes of its own mesh of the table (HypothesisGpu::tile.z); a
// textured mesh samples its own layer of the table's texture array.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_8bit_storage : require
#extension GL_EXT_shader_explicit_arithmetic_types_int64 : require
#include "gpu_layouts.h"
#include "raster_common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, set = 0, binding = 0) readonly buffer Visibility { uvec2 visibility[]; };
layout(std430, set = 0, binding = 1) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(std430, set = 0, binding = 2) writeonly buffer Masks { uint8_t mask_out[]; };
layout(std430, set = 0, binding = 3) writeonly buffer Depths { float depth_out[]; };
layout(std430, set = 0, binding = 4) writeonly buffer Colors { uint8_t color_out[]; };
layout(std430, set = 0, binding = 5) readonly buffer Positions { float positions[]; };
layout(std430, set = 0, binding = 6) readonly buffer Normals { float normals[]; };
layout(std430, set = 0, binding = 7) readonly buffer VertexColors { float vertex_colors[]; };
layout(std430, set = 0, binding = 8) readonly buffer Texcoords { vec2 texcoords[]; };
layout(std430, set = 0, binding = 9) readonly buffer Indices { uint indices[]; };
layout(set = 0, binding = 10) uniform sampler2DArray albedo_texture;
layout(std430, set = 0, binding = 11) readonly buffer Meshes { MeshEntryGpu meshes[]; };
layout(push_constant) uniform Push { ExportPush pc; };

vec3 vec3_at(uint v, uint which) {
  if (which == 0u) return vec3(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
  if (which == 1u) return vec3(normals[3u * v], normals[3u * v + 1u], normals[3u * v + 2u]);
  return vec3(vertex_colors[3u * v], vertex_colors[3u * v + 1u], vertex_colors[3u * v + 2u]);
}

// The diffuse factor at a surface point (camera frame) of normal `normal`. The headlight
// (pc.light.xyz zero, the default): a light at the camera, two-sided, |n . v| with v towards the
// camera. A directional light towards pc.light.xyz: the normal of the side the camera sees, and
// n . l clamped at 0, so that a side turned away from the light gets the ambient term alone.
float lambert(vec3 normal, vec3 surface) {
  const vec3 view = normalize(-surface);
  if (pc.light.xyz == vec3(0.0)) return abs(dot(normal, view));
  const vec3 seen = dot(normal, view) < 0.0 ? -normal : normal;
  return max(dot(seen, pc.light.xyz), 0.0);
}

// Shading of `triangle` (of `mesh`) at pixel (x, y): the camera ray through the pixel centre
// meets the triangle's plane; barycentrics there interpolate the vertex attributes
// (perspective-correct, and valid for triangles the rasteriser clipped).
vec3 shade(HypothesisGpu h, MeshEntryGpu mesh, uint triangle, uint x, uint y) {
  const uint first = mesh.first_index + 3u * triangle;
  const uint i0 = mesh.first_vertex + indices[first], i1 = mesh.first_vertex + indices[first + 1u],
             i2 = mesh.first_vertex + indices[first + 2u];
  const vec3 p0 = to_camera(h, vec3_at(i0, 0u)), p1 = to_camera(h, vec3_at(i1, 0u)), p2 = to_camera(h, vec3_at(i2, 0u));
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
  const vec3 normal = normalize(R * (bary.x * vec3_at(i0, 1u) + bary.y * vec3_at(i1, 1u) + bary.z * vec3_at(i2, 1u)));
  vec3 albedo = bary.x * vec3_at(i0, 2u) + bary.y * vec3_at(i1, 2u) + bary.z * vec3_at(i2, 2u);
  if (mesh.textured != 0u) {
    const vec2 uv = bary.x * texcoords[i0] + bary.y * texcoords[i1] + bary.z * texcoords[i2];
    albedo *= textureLod(albedo_texture, vec3(uv, float(mesh.texture_layer)), 0.0).rgb;
  }
  const vec3 surface = bary.x * p0 + bary.y * p1 + bary.z * p2;
  return albedo * (pc.params.y + pc.params.z * lambert(normal, surface));
}

void main() {
  const uint W = uint(pc.sizes.x), H = uint(pc.sizes.y);
  const uint x = gl_GlobalInvocationID.x, y = gl_GlobalInvocationID.y;
  if (x >= W || y >= H || gl_GlobalInvocationID.z >= uint(pc.sizes.z)) return;
  const uint n = uint(pc.what.w) + gl_GlobalInvocationID.z;
  const uvec2 v = visibility[n * W * H + y * W + x];
  const bool covered = v.x != 0u;
  const uint pixel = (uint(pc.sizes.w) + n) * W * H + y * W + x;
  if (pc.what.x != 0) mask_out[pixel] = uint8_t(covered ? 255u : 0u);
  if (pc.what.y != 0) depth_out[pixel] = covered ? pc.params.x / uintBitsToFloat(v.y) : 0.0;
  if (pc.what.z != 0) {
    const HypothesisGpu h = hyps[n];
    const uvec3 rgb = covered ? uvec3(round(clamp(shade(h, meshes[h.tile.z], v.x - 1u, x, y), 0.0, 1.0) * 255.0))
                              : uvec3(0u);
    color_out[3u * pixel + 0u] = uint8_t(rgb.r);
    color_out[3u * pixel + 1u] = uint8_t(rgb.g);
    color_out[3u * pixel + 2u] = uint8_t(rgb.b);
  }
}
