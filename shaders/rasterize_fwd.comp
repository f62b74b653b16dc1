#version 450
// RasterizeToPixelsFwd: one workgroup per 16x16 tile; front-to-back alpha blending of the tile's depth-sorted
// splats, loaded into shared memory in batches; one invocation per pixel (GPUs; CPU drivers run
// rasterize_fwd_subgroup.comp). PPT > 1 (several pixels per invocation, with row/segment loops over a splat's
// support box, raster_tile.glsl) is the layout CPU drivers used before, kept for benchmarks.
// Writes rgb + transmittance, expected depth, C feature channels and the list position of the last contribution.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "raster_tile.glsl"

layout(local_size_x_id = 2) in;
layout(constant_id = 0) const uint FEAT_C = 0;
layout(constant_id = 1) const uint BATCH = 64;
layout(constant_id = 2) const uint THREADS = 256;
layout(constant_id = 3) const uint PPT = 1;  // THREADS * PPT = 256
const uint FEAT_ARR = FEAT_C + 1u;            // local arrays cannot have size 0
const uint SEG = TILE_SIZE / THREADS;         // 0 when THREADS > 16: no row/segment loops

layout(std430, binding = 0) readonly buffer CameraBuf { RasterCamera cam; };
layout(std430, binding = 1) readonly buffer SplatBuf { Splat2D splats[]; };
layout(std430, binding = 2) readonly buffer FeatBuf { float features[]; };
layout(std430, binding = 3) readonly buffer SortedIndex { uint sorted_index[]; };
layout(std430, binding = 4) readonly buffer IsectGauss { uint isect_gauss[]; };
layout(std430, binding = 5) readonly buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = 6) writeonly buffer OutRgbT { vec4 out_rgbt[]; };
layout(std430, binding = 7) writeonly buffer OutDepth { float out_depth[]; };
layout(std430, binding = 8) writeonly buffer OutFeat { float out_feat[]; };
layout(std430, binding = 9) writeonly buffer OutCount { uint out_count[]; };

shared vec4 s_xyzo[BATCH];
shared vec4 s_conic[BATCH];
shared vec4 s_rgb[BATCH];
shared float s_feat[BATCH * FEAT_ARR];
shared uint s_alive[2];

vec2 pf[PPT];
float T[PPT], D[PPT];
vec3 C[PPT];
float F[PPT * FEAT_ARR];
uint last[PPT];
bool done[PPT];
uint alive;  // pixels of this invocation still blending

void blend(uint q, uint i, uint pos) {
  if (done[q]) return;
  vec4 xyzo = s_xyzo[i];
  vec2 d = xyzo.xy - pf[q];
  if (abs(d.x) > s_conic[i].w || abs(d.y) > s_rgb[i].w) return;  // outside the exact support box
  vec3 co = s_conic[i].xyz;
  float power = -0.5 * (co.x * d.x * d.x + co.z * d.y * d.y) - co.y * d.x * d.y;
  if (power > 0.0) return;
  float alpha = min(ALPHA_MAX, xyzo.w * exp(power));
  if (alpha < ALPHA_MIN) return;
  float nextT = T[q] * (1.0 - alpha);
  if (nextT < T_MIN) {
    done[q] = true;
    --alive;
    return;
  }
  float w = alpha * T[q];
  C[q] += w * s_rgb[i].xyz;
  D[q] += w * xyzo.z;
  for (uint c = 0u; c < FEAT_C; ++c) F[q * FEAT_ARR + c] += w * s_feat[i * FEAT_ARR + c];
  T[q] = nextT;
  last[q] = pos + 1u;
}

void main() {
  uvec2 tile = gl_WorkGroupID.xy;
  uint tid = gl_LocalInvocationIndex;
  uint W = cam.dims.x, H = cam.dims.y;
  uvec2 origin = tile * TILE_SIZE;
  uvec2 range = ranges[tile.y * cam.dims.z + tile.x];
  alive = 0u;
  for (uint q = 0u; q < PPT; ++q) {
    uvec2 px = origin + tilePixel(tid, q, THREADS);
    pf[q] = vec2(px) + 0.5;
    T[q] = 1.0;
    D[q] = 0.0;
    C[q] = vec3(0.0);
    last[q] = 0u;
    done[q] = !(px.x < W && px.y < H);
    if (!done[q]) ++alive;
    for (uint c = 0u; c < FEAT_ARR; ++c) F[q * FEAT_ARR + c] = 0.0;
  }

  if (tid < 2u) s_alive[tid] = 0u;
  barrier();
  uint b = 0u;
  for (uint base = range.x; base < range.y; base += BATCH, ++b) {
    if (alive > 0u) atomicAdd(s_alive[b & 1u], 1u);
    if (tid == 0u) s_alive[(b + 1u) & 1u] = 0u;
    uint cnt = min(BATCH, range.y - base);
    for (uint l = tid; l < cnt; l += THREADS) {
      uint g = isect_gauss[sorted_index[base + l]];
      Splat2D s = splats[g];
      s_xyzo[l] = s.xy_depth_opacity;
      s_conic[l] = s.conic_radius;
      s_rgb[l] = s.rgb;
      for (uint c = 0u; c < FEAT_C; ++c) s_feat[l * FEAT_ARR + c] = features[g * FEAT_C + c];
    }
    barrier();
    if (s_alive[b & 1u] == 0u) break;
    for (uint i = 0u; i < cnt; ++i) {
      uint pos = base - range.x + i;
      if (SEG > 0u) {
        ivec2 lo, hi;
        supportRange(s_xyzo[i].xy, vec2(s_conic[i].w, s_rgb[i].w), vec2(origin), THREADS, lo, hi);
        for (int r = lo.y; r <= hi.y; ++r)
          for (int sg = lo.x; sg <= hi.x; ++sg) blend(uint(r) * SEG + uint(sg), i, pos);
      } else {
        for (uint q = 0u; q < PPT; ++q) blend(q, i, pos);
      }
    }
    barrier();
  }
  for (uint q = 0u; q < PPT; ++q) {
    uvec2 px = origin + tilePixel(tid, q, THREADS);
    if (px.x >= W || px.y >= H) continue;
    uint p = px.y * W + px.x;
    out_rgbt[p] = vec4(C[q] + T[q] * cam.background.xyz, T[q]);
    out_depth[p] = D[q];
    for (uint c = 0u; c < FEAT_C; ++c) out_feat[p * FEAT_C + c] = F[q * FEAT_ARR + c];
    out_count[p] = last[q];
  }
}
