// Row spans of one snapped triangle OR-ed into the shared bit mask of silhouette_stats.comp.
// The rule is raster_fill.glsl's, solved per row instead of tested per pixel: with the edge
// functions E_e(i) = row_e + i * step_e over the row's samples i in [0, columns) (top-left bias
// already in row_e), the covered samples are those where all three are >= 0, an interval.
// `first` is the box's first sample (column, row).
//
// span32: every edge-function value over the box fits in 32 bits (nearly every triangle). Each
// end is estimated by a float quotient (off by at most one), then settled by evaluating E exactly
// at it: llvmpipe has no vector integer division, so exact quotients would run lane by lane.
// span64: the rest, with exact 64-bit quotients.

void or_row_span(int y, int x_lo, int x_hi) {
  const uint row_word = uint(y) * uint(pc.sizes.z);
  for (int w = x_lo >> 5; w <= x_hi >> 5; ++w) {
    const int b0 = max(x_lo - 32 * w, 0), b1 = min(x_hi - 32 * w, 31);
    atomicOr(s_mask[row_word + uint(w)], (0xFFFFFFFFu >> uint(31 - (b1 - b0))) << uint(b0));
  }
}

void span32(ivec3 row, ivec3 step_x, ivec3 step_y, ivec2 first, int columns, int rows) {
  for (int j = 0; j < rows; ++j) {
    int lo = 0, hi = columns - 1;
    for (int e = 0; e < 3; ++e) {
      const int r = row[e], s = step_x[e];
      if (s > 0) {         // E rises along the row: the first i with E(i) >= 0
        int i = clamp(int(ceil(float(-r) / float(s))), 0, columns - 1);
        if (r + i * s < 0) ++i;
        else if (i > 0 && r + (i - 1) * s >= 0) --i;
        lo = max(lo, i);
      } else if (s < 0) {  // E falls: the last i with E(i) >= 0
        int i = clamp(int(floor(float(r) / float(-s))), 0, columns - 1);
        if (r + i * s < 0) --i;
        else if (i < columns - 1 && r + (i + 1) * s >= 0) ++i;
        hi = min(hi, i);
      } else if (r < 0) {
        hi = -1;
      }
    }
    if (lo <= hi) or_row_span(first.y + j, first.x + lo, first.x + hi);
    row += step_y;
  }
}

void span64(i64vec3 row, i64vec3 step_x, i64vec3 step_y, ivec2 first, int columns, int rows) {
  for (int j = 0; j < rows; ++j) {
    int64_t lo = 0, hi = columns - 1;
    for (int e = 0; e < 3; ++e) {
      // With one sample per row the step is never taken (and not bounded): E(0) decides.
      const int64_t r = row[e], s = columns > 1 ? step_x[e] : int64_t(0);
      if (s > 0) {
        if (r < 0) lo = max(lo, (-r - 1) / s + 1);  // ceil(-r / s)
      } else if (s < 0) {
        hi = r < 0 ? int64_t(-1) : min(hi, r / -s);
      } else if (r < 0) {
        hi = -1;
      }
    }
    if (lo <= hi) or_row_span(first.y + j, first.x + int(lo), first.x + int(hi));
    row += step_y;
  }
}
