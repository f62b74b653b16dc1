#version 450
// RasterizeToPixelsBwd: one workgroup per tile, walking the tile's list back to front and reconstructing
// transmittance; one invocation per pixel (GPUs; CPU drivers run rasterize_bwd_subgroup.comp). Each splat's
// gradient is reduced over the workgroup in a fixed order (subgroupAdd, then the subgroup partials in index order)
// and written to the splat's own intersection slot: no float atomics, same inputs give the same bits.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_vote : require
#extension GL_EXT_control_flow_attributes : require
#include "raster_layout.h"
#include "blend.glsl"
#include "loop_guard.glsl"

const uint THREADS = TILE_SIZE * TILE_SIZE;
layout(local_size_x = THREADS) in;
layout(constant_id = 0) const uint FEAT_C = 0;
layout(constant_id = 1) const uint BATCH = 16;
layout(constant_id = 2) const uint NUM_SG = 32;  // subgroups per workgroup
// 0: the feature gradients reach only the features (the fields do not move the geometry), 1: also alpha.
layout(constant_id = 3) const uint FEATURES_TO_GEOMETRY = 1;
// 1: also the sums of |dL/dmean2d| of each pixel (record entries GRAD2D_ABS_MEAN2D, +1); 0: zeros there.
layout(constant_id = 4) const uint ABS_MEAN2D = 0;
const uint FEAT_ARR = FEAT_C + 1u;
const uint V = GRAD2D_BASE + FEAT_C;   // record length in s_part
const uint VS = gradStride(FEAT_C);     // record stride in the slots

// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
layout(std430, binding = RASTER_BWD_SPLATS) readonly buffer SplatBuf { Splat2D splats[]; };
layout(std430, binding = RASTER_BWD_FEATURES) readonly buffer FeatBuf { float features[]; };
layout(std430, binding = RASTER_BWD_SORTED_INDEX) readonly buffer SortedIndex { uint sorted_index[]; };
layout(std430, binding = RASTER_BWD_GAUSS) readonly buffer ListGauss { uint list_gauss[]; };
layout(std430, binding = RASTER_BWD_RANGES) readonly buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = RASTER_BWD_OUT_RGBT) readonly buffer OutRgbT { vec4 out_rgbt[]; };
layout(std430, binding = RASTER_BWD_OUT_COUNT) readonly buffer OutCount { uint out_count[]; };
layout(std430, binding = RASTER_BWD_GRAD_RGBA) readonly buffer GradRgbA { vec4 grad_rgba[]; };  // dL/d(rgb), dL/d(alpha = 1 - T)
layout(std430, binding = RASTER_BWD_GRAD_DEPTH) readonly buffer GradDepth { float grad_depth[]; };
layout(std430, binding = RASTER_BWD_GRAD_FEATURES) readonly buffer GradFeat { float grad_feat[]; };
layout(std430, binding = RASTER_BWD_SLOTS) writeonly buffer Slots { float slots[]; };  // [intersection index * VS + k]
layout(std430, binding = RASTER_BWD_LOOP_STATUS) buffer LoopStatus { uint loop_status[]; };

shared vec4 s_xyzo[BATCH];
shared vec4 s_conic[BATCH];
shared vec4 s_rgb[BATCH];
shared float s_feat[BATCH * FEAT_ARR];
shared uint s_slot[BATCH];
shared float s_part[BATCH * NUM_SG * V];

// State of this invocation's pixel. dL/d(alpha) of a splat is T q - S / (1 - alpha), with q its own dot product of
// the pixel gradients with (rgb, depth, features) and S the same for the splats behind it, weighted by their w, plus
// the background's terms (as in rasterize_bwd_subgroup.comp).
uint count;
vec2 pf;
vec4 gC;
float gD, T, S;
float gF[FEAT_ARR];
// Gradient record of the current splat at this invocation's pixel.
float v[GRAD2D_BASE];
float vf[FEAT_ARR];
bool contributed;

void backPixel(uint i, uint pos) {
  if (pos >= count) return;
  vec4 xyzo = s_xyzo[i];
  vec4 co4 = s_conic[i];
  vec4 rgb4 = s_rgb[i];
  vec2 d = xyzo.xy - pf;
  if (outsideSupport(d.x, d.y, co4.w, rgb4.w)) return;
  vec3 co = co4.xyz;
  vec3 rgb = rgb4.xyz;
  float power = -0.5 * (co.x * d.x * d.x + co.z * d.y * d.y) - co.y * d.x * d.y;
  float G = exp(power);
  float raw = xyzo.w * G;
  float alpha = splatAlpha(raw);
  if (!splatBlends(power, alpha)) return;
  contributed = true;
  float inv = 1.0 / (1.0 - alpha);
  float Ti = T * inv;
  float w = alpha * Ti;
  vec4 g4 = gC;
  float q = dot(g4.xyz, rgb) + gD * xyzo.z;
  [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) {
    float gf = gF[c];
    if (FEATURES_TO_GEOMETRY != 0u) q += gf * s_feat[i * FEAT_ARR + c];
    vf[c] += w * gf;
  }
  float dalpha = Ti * q - inv * S;
  S += w * q;
  T = Ti;
  v[6] += w * g4.x;
  v[7] += w * g4.y;
  v[8] += w * g4.z;
  v[9] += w * gD;
  if (!alphaClamped(raw)) {
    float dpower = dalpha * alpha;
    v[5] += dalpha * G;
    v[0] += -dpower * (co.x * d.x + co.y * d.y);
    v[1] += -dpower * (co.z * d.y + co.y * d.x);
    v[2] += -0.5 * dpower * d.x * d.x;
    v[3] += -dpower * d.x * d.y;
    v[4] += -0.5 * dpower * d.y * d.y;
  }
}

void main() {
  uvec2 tile = gl_WorkGroupID.xy;
  uint tid = gl_LocalInvocationIndex;
  uint W = cam.dims.x, H = cam.dims.y;
  uvec2 origin = tile * TILE_SIZE;
  uvec2 range = ranges[tile.y * cam.dims.z + tile.x];
  uvec2 px = origin + uvec2(tid % TILE_SIZE, tid / TILE_SIZE);
  bool inside = px.x < W && px.y < H;
  uint p = inside ? px.y * W + px.x : 0u;
  pf = vec2(px) + 0.5;
  float Tfinal = inside ? out_rgbt[p].w : 1.0;
  count = inside ? out_count[p] : 0u;
  gC = inside ? grad_rgba[p] : vec4(0.0);
  gD = inside ? grad_depth[p] : 0.0;
  T = Tfinal;
  // The background is seen through Tfinal (color Tfinal bg), and alpha = 1 - Tfinal: both lose a splat's share.
  S = Tfinal * (dot(gC.xyz, cam.background.xyz) - gC.w);
  [[unroll]] for (uint c = 0u; c < FEAT_ARR; ++c) gF[c] = 0.0;
  if (inside)
    [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) gF[c] = grad_feat[p * FEAT_C + c];

  uint total = range.y - range.x;
  uint nbatches = (total + BATCH - 1u) / BATCH;
  for (uint bi = nbatches; bi-- > 0u;) {
    uint base = range.x + bi * BATCH;
    uint cnt = min(BATCH, range.y - base);
    barrier();
    for (uint l = tid; l < cnt; l += THREADS) {
      uint j = sorted_index[base + l];
      uint g = list_gauss[base + l];
      Splat2D s = splats[g];
      s_xyzo[l] = s.xy_depth_opacity;
      s_conic[l] = s.conic_radius;
      s_rgb[l] = s.rgb;
      s_slot[l] = j;
      [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) s_feat[l * FEAT_ARR + c] = features[g * FEAT_C + c];
    }
    barrier();
    for (uint i = cnt; i-- > 0u;) {
      [[unroll]] for (uint k = 0u; k < GRAD2D_BASE; ++k) v[k] = 0.0;
      [[unroll]] for (uint c = 0u; c < FEAT_ARR; ++c) vf[c] = 0.0;
      contributed = false;
      uint pos = bi * BATCH + i;  // position in the tile's list
      backPixel(i, pos);
      uint po = (i * NUM_SG + gl_SubgroupID) * V;
      // Subgroups without a contribution write zeros instead of reducing; the condition is uniform within the
      // subgroup, so the reduction order stays fixed.
      if (subgroupAny(contributed)) {
        [[unroll]] for (uint k = 0u; k < GRAD2D_TERMS; ++k) {
          float s = subgroupAdd(v[k]);
          if (subgroupElect()) s_part[po + k] = s;
        }
        [[unroll]] for (uint k = GRAD2D_ABS_MEAN2D; k < GRAD2D_ABS_MEAN2D + 2u; ++k) {
          // v holds this pixel's own contribution alone (one pixel per invocation): its magnitude, summed.
          float s = ABS_MEAN2D != 0u ? subgroupAdd(abs(v[k - GRAD2D_ABS_MEAN2D])) : 0.0;
          if (subgroupElect()) s_part[po + k] = s;
        }
        [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) {
          float s = subgroupAdd(vf[c]);
          if (subgroupElect()) s_part[po + GRAD2D_BASE + c] = s;
        }
      } else if (subgroupElect()) {
        [[unroll]] for (uint k = 0u; k < V; ++k) s_part[po + k] = 0.0;
      }
    }
    barrier();
    for (uint o = tid; o < cnt * V; o += THREADS) {
      uint i = o / V, k = o - i * V;
      float sum = 0.0;
      [[unroll]] for (uint sg = 0u; sg < NUM_SG; ++sg) sum += s_part[(i * NUM_SG + sg) * V + k];
      slots[s_slot[i] * VS + k] = sum;
    }
  }
  if (loopBudgetSpent((cam.dims.x >> 31) + 2u)) loop_status[LOOP_STATUS_BWD] = 1u;
}
