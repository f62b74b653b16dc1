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
#endif
