// Shared by the passes that turn a hypothesis' triangles into pixels or shade them.

// Object point -> camera frame of hypothesis h.
vec3 to_camera(HypothesisGpu h, vec3 p) {
  vec4 ph = vec4(p, 1.0);
  return vec3(dot(h.pose_row0, ph), dot(h.pose_row1, ph), dot(h.pose_row2, ph));
}

// Visibility word: depth bits high (so max = nearest), triangle index + 1 low.
uint64_t visibility_word(float d, uint triangle) {
  return (uint64_t(floatBitsToUint(d)) << 32) | uint64_t(triangle + 1u);
}
