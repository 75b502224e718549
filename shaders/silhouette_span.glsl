// Row spans of one snapped triangle OR-ed into the shared bit mask of silhouette_stats.comp.
// The rule is raster_fill.glsl's, solved per row instead of tested per pixel: with the edge
// functions E_e(i) = row_e + i * s_e over the row's samples i in [0, columns) (top-left bias
// already in row_e, s_e = step_x), the covered samples are those where all three are >= 0, an
// interval. An edge with s_e > 0 bounds it below (the first i with E_e(i) >= 0), one with
// s_e < 0 above (the last), one with s_e = 0 (level) takes the whole row or none of it.
//
// Each bound is the root q = -row_e / s_e rounded (up for a lower bound, down for an upper),
// estimated in float from a reciprocal set up once per triangle, and settled by evaluating E_e
// exactly at the estimate: llvmpipe has no vector integer division. |row_e| < 2^31 and
// |s_e| < 2^23 (triangle_setup.glsl, setup_edges32), so the estimate's relative error is below
// 2^-21: under half a sample where |q| < 2^20, and where |q| is larger the estimate lies beyond
// the box on the same side as q, so that clamping both to the box gives the same sample. After
// the clamp the estimate is within one sample of the bound, and one step on (E_e < 0 there) or
// one step back (E_e >= |s_e| there: the sample before it is covered too) makes it exact.
//
// The edges are handled as vectors with selects, not branches: llvmpipe runs every branch of a
// shader whichever lanes take it, so a branch per edge direction costs all of them.

void or_row_span(int y, int x_lo, int x_hi) {
  const uint row_word = uint(y) * uint(pc.sizes.z);
  for (int w = x_lo >> 5; w <= x_hi >> 5; ++w) {
    const int b0 = max(x_lo - 32 * w, 0), b1 = min(x_hi - 32 * w, 31);
    atomicOr(s_mask[row_word + uint(w)], (0xFFFFFFFFu >> uint(31 - (b1 - b0))) << uint(b0));
  }
}

bvec3 both(bvec3 a, bvec3 b) { return bvec3(uvec3(a) & uvec3(b)); }

void fill_spans(EdgeSetup32 t) {
  const ivec3 s = t.step_x;
  const bvec3 rising = greaterThan(s, ivec3(0)), level = equal(s, ivec3(0));
  const ivec3 toward_inside = sign(s), reach = abs(s);
  const vec3 inverse = mix(vec3(1.0) / vec3(s), vec3(0.0), level);
  const int last = t.columns - 1;
  ivec3 row = t.row;
  for (int j = 0; j < t.rows; ++j) {
    const vec3 q = clamp(vec3(-row) * inverse, -1.0, float(t.columns));
    ivec3 i = clamp(ivec3(mix(floor(q), ceil(q), rising)), 0, last);
    const ivec3 e = row + i * s;
    const ivec3 back = i - toward_inside;
    const bvec3 back_covered =
        both(greaterThanEqual(e, reach), both(greaterThanEqual(back, ivec3(0)), lessThanEqual(back, ivec3(last))));
    i = mix(mix(i, back, back_covered), i + toward_inside, lessThan(e, ivec3(0)));
    const ivec3 whole_or_none = mix(ivec3(t.columns), ivec3(0), greaterThanEqual(row, ivec3(0)));
    const ivec3 lower = mix(mix(ivec3(0), i, rising), whole_or_none, level);
    const ivec3 upper = mix(i, ivec3(last), bvec3(uvec3(rising) | uvec3(level)));
    const int lo = max(lower.x, max(lower.y, lower.z)), hi = min(upper.x, min(upper.y, upper.z));
    if (lo <= hi) or_row_span(t.first.y + j, t.first.x + lo, t.first.x + hi);
    row += t.step_y;
  }
}
