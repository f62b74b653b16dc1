// Exact tile culling, one row of tiles at a time: which tiles of row ty hold a pixel center that the splat may draw,
// one inside the image and inside the splat's support box, that the ellipse {d : d^T K d <= level} (K = conic,
// d = pixel - mean) reaches? Those centers of the row span the band dy in [ts ty + 0.5, min(ts ty + ts, H) - 0.5]
// - mean.y cut by the box's [-ext.y, ext.y]; the ellipse cut by that band reaches x from the leftmost to the
// rightmost point of the cut, each at the ellipse's own extreme point clamped into the band (convexity); cut by the
// box's [-ext.x, ext.x] and at the image's last center W - 0.5, the tiles whose pixel centers meet that interval
// form a run. Centers past the image edge (a partial last tile column or row) and outside the box are never drawn
// (the rasterizers test every pixel against the box), so a splat that reaches only those gets no entries. O(1) per
// row, where a test per tile cost ProjectFwd and EmitIntersections a loop over every tile of a large splat's
// rectangle. Used identically when counting and emitting intersections, so the two agree entry for entry.
#ifndef SPLATREL_TILE_CULL_GLSL
#define SPLATREL_TILE_CULL_GLSL

// The ellipse of a splat where alpha >= 1/255: d^T conic d <= alphaLevel(opacity). One expression for ProjectFwd,
// EmitIntersections and the rasterizers, so counting and emitting agree bit for bit.
float alphaLevel(float opacity) { return 2.0 * log(opacity / ALPHA_MIN); }

// The ellipse d^T conic d <= level with its per-splat constants computed once (a splat's rows reuse them).
struct Ellipse {
  float A, B, det, L, ymax, yr;
};
Ellipse ellipseOf(vec3 conic, float level) {
  Ellipse e;
  // Margin: a pixel center with alpha just under 1/255 in float rounding is kept.
  e.L = level * 1.001 + 1e-3;
  e.A = conic.x;
  e.B = conic.y;
  float C = conic.z;
  e.det = e.A * C - e.B * e.B;
  e.ymax = sqrt(e.A * e.L / e.det);  // half-height of the ellipse
  // Rightmost point of the ellipse at dy = -B / C x_max with x_max = sqrt(L C / det); the leftmost at -dy.
  e.yr = -e.B * sqrt(e.L / (C * e.det));
  return e;
}

// The ellipse cut by the band dy in [ylo, yhi] (relative to the mean) reaches dx in [x.x, x.y]; empty: x.x > x.y.
vec2 bandExtent(Ellipse e, float ylo, float yhi) {
  float lo = max(ylo, -e.ymax), hi = min(yhi, e.ymax);
  if (!(lo <= hi)) return vec2(1.0, -1.0);
  float dyR = clamp(e.yr, lo, hi), dyL = clamp(-e.yr, lo, hi);
  return vec2((-e.B * dyL - sqrt(max(0.0, e.A * e.L - e.det * dyL * dyL))) / e.A,
              (-e.B * dyR + sqrt(max(0.0, e.A * e.L - e.det * dyR * dyR))) / e.A);
}

// What the tile rows of one splat need: its mean, ellipse and support box (half-extents about the mean), the box
// widened for the rasterizers' float test of a pixel against it: a pixel center they would draw is never cut off.
struct RowCull {
  vec2 mean, box;
  Ellipse e;
};
RowCull rowCullOf(Splat2D s, float level) {
  RowCull c;
  c.mean = s.xy_depth_opacity.xy;
  vec2 ext = vec2(s.conic_radius.w, s.rgb.w);
  c.box = ext + 1e-3 + 1e-6 * (abs(c.mean) + ext);
  c.e = ellipseOf(s.conic_radius.xyz, level);
  return c;
}

// Tiles [x0, x1) of row ty (tile size ts), within rectangle r, that the splat reaches at pixel centers inside the
// image (dims = width, height) and its support box; x0 == x1 when none.
uvec2 rowTiles(RowCull c, uvec4 r, uint ty, uint ts, uvec2 dims) {
  float ylo = float(ty * ts) + 0.5 - c.mean.y;
  float yhi = ylo + float(min(ts, dims.y - ty * ts) - 1u);  // the row's last center inside the image
  vec2 x = bandExtent(c.e, max(ylo, -c.box.y), min(yhi, c.box.y));
  float xl = c.mean.x + max(x.x, -c.box.x), xr = min(c.mean.x + min(x.y, c.box.x), float(dims.x) - 0.5);
  if (!(x.x <= x.y && xl <= xr)) return uvec2(r.x);
  float t = float(ts);
  // Tile x holds pixel centers [ts x + 0.5, ts x + ts - 0.5]; clamped as floats first (huge splats).
  float x0 = clamp(ceil((xl - (t - 0.5)) / t), float(r.x), float(r.z));
  float x1 = clamp(floor((xr - 0.5) / t) + 1.0, float(r.x), float(r.z));
  return uvec2(uint(x0), uint(max(x0, x1)));
}

// Does the ellipse reach a pixel center of the rectangle [lo, hi] (pixel-center coordinates)? The rasterizers' test
// per block: tighter than the support box, whose corners the ellipse leaves empty.
bool ellipseReachesRect(vec2 mean, vec3 conic, float level, vec2 lo, vec2 hi) {
  vec2 x = bandExtent(ellipseOf(conic, level), lo.y - mean.y, hi.y - mean.y);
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


// Tiles of rectangle r (size ts) that the splat reaches (rowTiles).
uint tilesTouched(RowCull c, uvec4 r, uint ts, uvec2 dims) {
  uint n = 0u;
  for (uint y = r.y; y < r.w; ++y) {
    uvec2 run = rowTiles(c, r, y, ts, dims);
    n += run.y - run.x;
  }
  return n;
}
#endif
