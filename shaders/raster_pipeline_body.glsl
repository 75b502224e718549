// The fixed-function rasteriser's vertex shader (real GPUs' strength, and the conventional
// baseline): instanced, each instance drawn into its own tile of an attachment-less atlas
// (raster_pipeline.vert) or its own framebuffer layer (raster_pipeline_layers.vert, LAYERED
// defined, tiles at the origin), the two layouts docs/engine.md compares; the fragment shader
// writes the visibility buffer. A batch is drawn as one instanced draw per run of consecutive
// hypotheses of the same mesh, with firstInstance the run's first hypothesis, so that
// gl_InstanceIndex is the hypothesis' index in the batch whatever the mix of meshes.
//
// In homogeneous form (everything times camera Z) the mapping stays linear, so clipping and
// interpolation are exact: x_tile * Z = fx X + (cx + 0.5) Z. Four clip distances keep each
// hypothesis inside its tile. z_clip = near, w = Z gives depth near / Z and clips Z < near.
layout(location = 0) in vec3 in_position;
layout(std430, set = 0, binding = 0) readonly buffer Hypotheses { HypothesisGpu hyps[]; };
layout(push_constant) uniform Push { RasterPush pc; };
layout(location = 0) flat out uint out_hypothesis;

out gl_PerVertex {
  vec4 gl_Position;
  float gl_ClipDistance[4];
};

void main() {
  const HypothesisGpu h = hyps[gl_InstanceIndex];
  const vec3 p = to_camera(h, in_position);
  const float xh = h.intrinsics.x * p.x + (h.intrinsics.z + 0.5) * p.z;
  const float yh = h.intrinsics.y * p.y + (h.intrinsics.w + 0.5) * p.z;
  gl_ClipDistance[0] = xh;
  gl_ClipDistance[1] = float(pc.sizes.x) * p.z - xh;
  gl_ClipDistance[2] = yh;
  gl_ClipDistance[3] = float(pc.sizes.y) * p.z - yh;
  const vec2 atlas = vec2(pc.sizes.zw);
  gl_Position = vec4(2.0 * (xh + float(h.tile.x) * p.z) / atlas.x - p.z,
                     2.0 * (yh + float(h.tile.y) * p.z) / atlas.y - p.z, pc.params.x, p.z);
  out_hypothesis = uint(gl_InstanceIndex);
#ifdef LAYERED
  gl_Layer = gl_InstanceIndex;
#endif
}
