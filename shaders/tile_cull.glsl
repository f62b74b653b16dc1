// Exact tile culling, one row of tiles at a time: which tiles of row ty hold a pixel center that the ellipse
// {d : d^T K d <= level} (K = conic, d = pixel - mean) reaches? The pixel centers of the row span the band
// dy in [ts ty + 0.5, ts ty + ts - 0.5] - mean.y; the ellipse cut by that band reaches x from the leftmost to the
// rightmost point of the cut, each at the ellipse's own extreme point clamped into the band (convexity), and the
// tiles whose pixel centers meet that interval form a run. O(1) per row, where a test per tile cost ProjectFwd and
// EmitIntersections a loop over every tile of a large splat's rectangle. Used identically when counting and
// emitting intersections, so the two agree entry for entry.
#ifndef SPLATREL_TILE_CULL_GLSL
#define SPLATREL_TILE_CULL_GLSL

// The ellipse of a splat where alpha >= 1/255: d^T conic d <= alphaLevel(opacity). One expression for ProjectFwd,
// EmitIntersections and the rasterizers, so counting and emitting agree bit for bit.
float alphaLevel(float opacity) { return 2.0 * log(opacity / ALPHA_MIN); }

// The ellipse cut by the band dy in [ylo, yhi] (relative to the mean) reaches dx in [x.x, x.y]; empty: x.x > x.y.
vec2 bandExtent(vec3 conic, float level, float ylo, float yhi) {
  // Margin: a pixel center with alpha just under 1/255 in float rounding is kept.
  float L = level * 1.001 + 1e-3;
  float A = conic.x, B = conic.y, C = conic.z;
  float det = A * C - B * B;
  float ymax = sqrt(A * L / det);  // half-height of the ellipse
  float lo = max(ylo, -ymax), hi = min(yhi, ymax);
  if (!(lo <= hi)) return vec2(1.0, -1.0);
  // Rightmost point of the ellipse at dy = -B / C x_max with x_max = sqrt(L C / det); the leftmost at -dy.
  float yr = -B * sqrt(L / (C * det));
  float dyR = clamp(yr, lo, hi), dyL = clamp(-yr, lo, hi);
  return vec2((-B * dyL - sqrt(max(0.0, A * L - det * dyL * dyL))) / A, (-B * dyR + sqrt(max(0.0, A * L - det * dyR * dyR))) / A);
}

// Tiles [x0, x1) of row ty (tile size ts), within rectangle r, that the ellipse reaches; x0 == x1 when none.
uvec2 rowTiles(vec2 mean, vec3 conic, float level, uvec4 r, uint ty, uint ts) {
  float ylo = float(ty * ts) + 0.5 - mean.y;
  vec2 x = bandExtent(conic, level, ylo, ylo + float(ts - 1u));
  if (!(x.x <= x.y)) return uvec2(r.x);
  float t = float(ts);
  // Tile x holds pixel centers [ts x + 0.5, ts x + ts - 0.5]; clamped as floats first (huge splats).
  float x0 = clamp(ceil((mean.x + x.x - (t - 0.5)) / t), float(r.x), float(r.z));
  float x1 = clamp(floor((mean.x + x.y - 0.5) / t) + 1.0, float(r.x), float(r.z));
  return uvec2(uint(x0), uint(max(x0, x1)));
}

// Does the ellipse reach a pixel center of the rectangle [lo, hi] (pixel-center coordinates)? The rasterizers' test
// per block: tighter than the support box, whose corners the ellipse leaves empty.
bool ellipseReachesRect(vec2 mean, vec3 conic, float level, vec2 lo, vec2 hi) {
  vec2 x = bandExtent(conic, level, lo.y - mean.y, hi.y - mean.y);
  return x.x <= x.y && mean.x + x.y >= lo.x && mean.x + x.x <= hi.x;
}

// Does splat s reach a pixel center of the block [lo, hi]: its support box, and with `exact` also its ellipse.
bool splatReachesBlock(Splat2D s, vec2 lo, vec2 hi, bool exact) {
  vec2 mean = s.xy_depth_opacity.xy, ext = vec2(s.conic_radius.w, s.rgb.w);
  return all(lessThanEqual(abs(clamp(mean, lo, hi) - mean), ext)) &&
         (!exact || ellipseReachesRect(mean, s.conic_radius.xyz, alphaLevel(s.xy_depth_opacity.w), lo, hi));
}

// Tiles [x0, x1) x [y0, y1) of size ts on a grid of W x H pixels that the support box xy +- ext may touch.
uvec4 tileRect(vec2 xy, vec2 ext, uint ts, uint W, uint H) {
  float t = float(ts);
  vec2 grid = vec2((W + ts - 1u) / ts, (H + ts - 1u) / ts);
  // clamped as floats first, so huge boxes convert to int safely
  vec2 lo = clamp(floor((xy - ext) / t), vec2(0.0), grid), hi = clamp(floor((xy + ext) / t) + 1.0, vec2(0.0), grid);
  return uvec4(lo, hi);
}

// Packs two tile rectangles (16-bit coordinates) into one uvec4: .xy the first, .zw the second.
uvec4 packTileRects(uvec4 a, uvec4 b) {
  return uvec4(a.x | (a.z << 16), a.y | (a.w << 16), b.x | (b.z << 16), b.y | (b.w << 16));
}
uvec4 unpackTileRect(uvec2 p) { return uvec4(p.x & 0xFFFFu, p.y & 0xFFFFu, p.x >> 16, p.y >> 16); }

// Tiles of rectangle r (size ts) whose pixel centers the ellipse reaches.
uint tilesTouched(vec2 mean, vec3 conic, float level, uvec4 r, uint ts) {
  uint n = 0u;
  for (uint y = r.y; y < r.w; ++y) {
    uvec2 run = rowTiles(mean, conic, level, r, y, ts);
    n += run.y - run.x;
  }
  return n;
}
#endif
