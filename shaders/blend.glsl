// The blend rule of all four rasterize kernels (forward and backward, per-pixel and subgroup), stated once; the C++
// reference (engine/raster/reference_rasterizer.cpp) states it again on its own, so the tests compare two statements.
#ifndef SPLATREL_BLEND_GLSL
#define SPLATREL_BLEND_GLSL

// Outside the splat's exact support box (half-widths from the projection): it does not touch the pixel.
bool outsideSupport(float dx, float dy, float halfWidth, float halfHeight) { return abs(dx) > halfWidth || abs(dy) > halfHeight; }
// A splat's alpha at a pixel from raw = opacity * falloff, clamped below 1 so that 1 / (1 - alpha) stays finite.
float splatAlpha(float raw) { return min(ALPHA_MAX, raw); }
// Above the clamp the alpha does not depend on opacity or falloff: no gradient reaches them.
bool alphaClamped(float raw) { return raw > ALPHA_MAX; }
// It blends when the pixel is inside its ellipse (power <= 0) and it is not negligible.
bool splatBlends(float power, float alpha) { return power <= 0.0 && alpha >= ALPHA_MIN; }
// The pixel is done before a splat that would leave less than T_MIN transmittance (that splat is not blended).
bool blendStops(float T, float alpha) { return T * (1.0 - alpha) < T_MIN; }

#endif
