// Pixel layout of a tile for the rasterizer kernels: invocation `tid` of THREADS owns the PPT pixels
// j = tid + THREADS * q (THREADS * PPT = 256). When THREADS <= 16 a tile row is made of SEG = 16 / THREADS segments
// of THREADS consecutive pixels, and q = row * SEG + segment, so a splat's support box maps to a range of rows and
// segments that is the same for every invocation: loops over it skip the pixels a splat cannot touch.
#ifndef SPLATREL_RASTER_TILE_GLSL
#define SPLATREL_RASTER_TILE_GLSL

// Local pixel (x, y) of slot q of invocation tid.
uvec2 tilePixel(uint tid, uint q, uint threads) {
  uint j = tid + threads * q;
  return uvec2(j % TILE_SIZE, j / TILE_SIZE);
}

// Rows [lo.y, hi.y] and segments [lo.x, hi.x] of a tile at `origin` that the support box of a splat at `xy` with
// half-extents `ext` may touch; empty when any lo > hi.
void supportRange(vec2 xy, vec2 ext, vec2 origin, uint threads, out ivec2 lo, out ivec2 hi) {
  // pixel index range, clamped first so huge boxes convert to int safely
  vec2 a = clamp(ceil(xy - ext - 0.5 - origin), -1.0, 16.0), b = clamp(floor(xy + ext - 0.5 - origin), -1.0, 16.0);
  int seg = int(TILE_SIZE / threads);
  lo = ivec2(max(0, int(a.x) / int(threads)), max(0, int(a.y)));
  hi = ivec2(min(seg - 1, int(b.x) < 0 ? -1 : int(b.x) / int(threads)), min(int(TILE_SIZE) - 1, int(b.y)));
  if (a.x < 0.0) lo.x = 0;
}
#endif
