#version 450
// RasterizeToPixelsFwd: one workgroup per 16x16 tile; front-to-back alpha blending of the tile's depth-sorted
// splats, loaded into shared memory in batches; one invocation per pixel (GPUs; CPU drivers run
// rasterize_fwd_subgroup.comp). Writes rgb + transmittance, expected depth, C feature channels and the list
// position of the last contribution.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "raster_layout.h"
#include "blend.glsl"
#include "loop_guard.glsl"

const uint THREADS = TILE_SIZE * TILE_SIZE;
layout(local_size_x = THREADS) in;
layout(constant_id = 0) const uint FEAT_C = 0;
layout(constant_id = 1) const uint BATCH = 64;
const uint FEAT_ARR = FEAT_C + 1u;  // local arrays cannot have size 0

// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
layout(std430, binding = RASTER_FWD_SPLATS) readonly buffer SplatBuf { Splat2D splats[]; };
layout(std430, binding = RASTER_FWD_FEATURES) readonly buffer FeatBuf { float features[]; };
layout(std430, binding = RASTER_FWD_GAUSS) readonly buffer ListGauss { uint list_gauss[]; };
layout(std430, binding = RASTER_FWD_RANGES) readonly buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = RASTER_FWD_OUT_RGBT) writeonly buffer OutRgbT { vec4 out_rgbt[]; };
layout(std430, binding = RASTER_FWD_OUT_DEPTH) writeonly buffer OutDepth { float out_depth[]; };
layout(std430, binding = RASTER_FWD_OUT_FEATURES) writeonly buffer OutFeat { float out_feat[]; };
layout(std430, binding = RASTER_FWD_OUT_COUNT) writeonly buffer OutCount { uint out_count[]; };
layout(std430, binding = RASTER_FWD_LOOP_STATUS) buffer LoopStatus { uint loop_status[]; };

shared vec4 s_xyzo[BATCH];
shared vec4 s_conic[BATCH];
shared vec4 s_rgb[BATCH];
shared float s_feat[BATCH * FEAT_ARR];
shared uint s_alive[2];

// State of this invocation's pixel.
vec2 pf;
float T, D;
vec3 C;
float F[FEAT_ARR];
uint last;
bool done;

void blend(uint i, uint pos) {
  if (done) return;
  vec4 xyzo = s_xyzo[i];
  vec2 d = xyzo.xy - pf;
  if (outsideSupport(d.x, d.y, s_conic[i].w, s_rgb[i].w)) return;
  vec3 co = s_conic[i].xyz;
  float power = -0.5 * (co.x * d.x * d.x + co.z * d.y * d.y) - co.y * d.x * d.y;
  float alpha = splatAlpha(xyzo.w * exp(power));
  if (!splatBlends(power, alpha)) return;
  if (blendStops(T, alpha)) {
    done = true;
    return;
  }
  float nextT = T * (1.0 - alpha);
  float w = alpha * T;
  C += w * s_rgb[i].xyz;
  D += w * xyzo.z;
  [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) F[c] += w * s_feat[i * FEAT_ARR + c];
  T = nextT;
  last = pos + 1u;
}

void main() {
  uvec2 tile = gl_WorkGroupID.xy;
  uint tid = gl_LocalInvocationIndex;
  uint W = cam.dims.x, H = cam.dims.y;
  uvec2 origin = tile * TILE_SIZE;
  uvec2 range = ranges[tile.y * cam.dims.z + tile.x];
  uvec2 px = origin + uvec2(tid % TILE_SIZE, tid / TILE_SIZE);
  bool inside = px.x < W && px.y < H;
  pf = vec2(px) + 0.5;
  T = 1.0;
  D = 0.0;
  C = vec3(0.0);
  last = 0u;
  done = !inside;
  [[unroll]] for (uint c = 0u; c < FEAT_ARR; ++c) F[c] = 0.0;

  // s_alive[b & 1]: invocations still blending when batch b starts; the workgroup stops when none is.
  if (tid < 2u) s_alive[tid] = 0u;
  barrier();
  uint b = 0u;
  for (uint base = range.x; base < range.y; base += BATCH, ++b) {
    if (!done) atomicAdd(s_alive[b & 1u], 1u);
    if (tid == 0u) s_alive[(b + 1u) & 1u] = 0u;
    uint cnt = min(BATCH, range.y - base);
    for (uint l = tid; l < cnt; l += THREADS) {
      uint g = list_gauss[base + l];
      Splat2D s = splats[g];
      s_xyzo[l] = s.xy_depth_opacity;
      s_conic[l] = s.conic_radius;
      s_rgb[l] = s.rgb;
      [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) s_feat[l * FEAT_ARR + c] = features[g * FEAT_C + c];
    }
    barrier();
    if (s_alive[b & 1u] == 0u) break;
    for (uint i = 0u; i < cnt; ++i) blend(i, base - range.x + i);
    barrier();
  }
  if (loopBudgetSpent((cam.dims.x >> 31) + 2u)) loop_status[LOOP_STATUS_FWD] = 1u;
  if (!inside) return;
  uint p = px.y * W + px.x;
  out_rgbt[p] = vec4(C + T * cam.background.xyz, T);
  out_depth[p] = D;
  [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) out_feat[p * FEAT_C + c] = F[c];
  out_count[p] = last;
}
