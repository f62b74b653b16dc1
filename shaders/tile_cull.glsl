// Exact tile culling: does the ellipse {d : d^T K d <= level} (K = conic, d = pixel - mean) contain the center of
// any pixel of the tile? Pixel centers of tile (tx, ty) of size ts span [ts tx + 0.5, ts tx + ts - 0.5]; the minimum of
// the quadratic over that rectangle is at the mean when it is inside, else on one of the four edges, each a 1D
// quadratic minimized in closed form. Used identically when counting and when emitting intersections.
#ifndef SPLATREL_TILE_CULL_GLSL
#define SPLATREL_TILE_CULL_GLSL

float edgeMin(float fixedOffset, float lo, float hi, float kFixed, float kCross, float kFree) {
  // q(t) = kFixed f^2 + 2 kCross f t + kFree t^2 over t in [lo, hi]
  float t = clamp(-kCross * fixedOffset / kFree, lo, hi);
  return kFixed * fixedOffset * fixedOffset + 2.0 * kCross * fixedOffset * t + kFree * t * t;
}

bool tileTouchesEllipse(vec2 mean, vec3 conic, float level, uint tx, uint ty, uint ts) {
  vec2 lo = vec2(tx, ty) * float(ts) + 0.5 - mean;
  vec2 hi = lo + float(ts - 1u);
  if (lo.x <= 0.0 && hi.x >= 0.0 && lo.y <= 0.0 && hi.y >= 0.0) return true;
  float m = min(min(edgeMin(lo.x, lo.y, hi.y, conic.x, conic.y, conic.z), edgeMin(hi.x, lo.y, hi.y, conic.x, conic.y, conic.z)),
                min(edgeMin(lo.y, lo.x, hi.x, conic.z, conic.y, conic.x), edgeMin(hi.y, lo.x, hi.x, conic.z, conic.y, conic.x)));
  // Margin: a tile whose nearest pixel center has alpha just under 1/255 in float rounding is kept.
  return m <= level * 1.001 + 1e-3;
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
  for (uint y = r.y; y < r.w; ++y)
    for (uint x = r.x; x < r.z; ++x)
      if (tileTouchesEllipse(mean, conic, level, x, y, ts)) ++n;
  return n;
}
#endif
