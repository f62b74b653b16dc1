#version 450
// RasterizeToPixelsBwd: one workgroup per tile, one invocation per pixel, walking the tile's list back to front
// and reconstructing transmittance. Each splat's gradient is reduced over the tile's 256 pixels in a fixed order
// (subgroupAdd, then the subgroup partials summed in index order) and written to the splat's own intersection
// slot: no float atomics, so the same inputs give the same bits.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "raster_layout.h"

layout(local_size_x = 16, local_size_y = 16) in;
layout(constant_id = 0) const uint FEAT_C = 0;
layout(constant_id = 1) const uint BATCH = 16;
layout(constant_id = 2) const uint NUM_SG = 32;  // subgroups per workgroup: 256 / subgroup size
const uint FEAT_ARR = FEAT_C + 1u;
const uint V = GRAD2D_BASE + FEAT_C;

layout(std430, binding = 0) readonly buffer CameraBuf { RasterCamera cam; };
layout(std430, binding = 1) readonly buffer SplatBuf { Splat2D splats[]; };
layout(std430, binding = 2) readonly buffer FeatBuf { float features[]; };
layout(std430, binding = 3) readonly buffer SortedIndex { uint sorted_index[]; };
layout(std430, binding = 4) readonly buffer IsectGauss { uint isect_gauss[]; };
layout(std430, binding = 5) readonly buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = 6) readonly buffer OutRgbT { vec4 out_rgbt[]; };
layout(std430, binding = 7) readonly buffer OutCount { uint out_count[]; };
layout(std430, binding = 8) readonly buffer GradRgbA { vec4 grad_rgba[]; };  // dL/d(rgb), dL/d(alpha = 1 - T)
layout(std430, binding = 9) readonly buffer GradDepth { float grad_depth[]; };
layout(std430, binding = 10) readonly buffer GradFeat { float grad_feat[]; };
layout(std430, binding = 11) writeonly buffer Slots { float slots[]; };  // [intersection index * V + k]

shared vec4 s_xyzo[BATCH];
shared vec4 s_conic[BATCH];
shared vec4 s_rgb[BATCH];
shared float s_feat[BATCH * FEAT_ARR];
shared uint s_slot[BATCH];
shared float s_part[BATCH * NUM_SG * V];

void main() {
  uvec2 tile = gl_WorkGroupID.xy;
  uint tid = gl_LocalInvocationIndex;
  uvec2 px = tile * TILE_SIZE + gl_LocalInvocationID.xy;
  uint W = cam.dims.x, H = cam.dims.y;
  bool inside = px.x < W && px.y < H;
  uint p = inside ? px.y * W + px.x : 0u;
  vec2 pf = vec2(px) + 0.5;
  uvec2 range = ranges[tile.y * cam.dims.z + tile.x];

  float Tfinal = inside ? out_rgbt[p].w : 1.0;
  uint count = inside ? out_count[p] : 0u;
  vec4 gC = inside ? grad_rgba[p] : vec4(0.0);
  float gD = inside ? grad_depth[p] : 0.0;
  float gF[FEAT_ARR];
  for (uint c = 0u; c < FEAT_ARR; ++c) gF[c] = 0.0;
  if (inside)
    for (uint c = 0u; c < FEAT_C; ++c) gF[c] = grad_feat[p * FEAT_C + c];
  vec3 bgT = Tfinal * cam.background.xyz;

  float T = Tfinal;
  vec3 accC = vec3(0.0);
  float accD = 0.0;
  float accF[FEAT_ARR];
  for (uint c = 0u; c < FEAT_ARR; ++c) accF[c] = 0.0;

  uint total = range.y - range.x;
  uint nbatches = (total + BATCH - 1u) / BATCH;
  float v[GRAD2D_BASE];  // fixed part of the gradient record
  float vf[FEAT_ARR];    // feature part
  for (uint bi = nbatches; bi-- > 0u;) {
    uint base = range.x + bi * BATCH;
    uint cnt = min(BATCH, range.y - base);
    barrier();
    if (tid < cnt) {
      uint j = sorted_index[base + tid];
      uint g = isect_gauss[j];
      Splat2D s = splats[g];
      s_xyzo[tid] = s.xy_depth_opacity;
      s_conic[tid] = s.conic_radius;
      s_rgb[tid] = s.rgb;
      s_slot[tid] = j;
      for (uint c = 0u; c < FEAT_C; ++c) s_feat[tid * FEAT_ARR + c] = features[g * FEAT_C + c];
    }
    barrier();
    for (uint i = cnt; i-- > 0u;) {
      for (uint k = 0u; k < GRAD2D_BASE; ++k) v[k] = 0.0;
      for (uint c = 0u; c < FEAT_ARR; ++c) vf[c] = 0.0;
      uint pos = bi * BATCH + i;  // position in the tile's list
      if (pos < count) {
        vec4 xyzo = s_xyzo[i];
        vec3 co = s_conic[i].xyz;
        vec2 d = xyzo.xy - pf;
        float power = -0.5 * (co.x * d.x * d.x + co.z * d.y * d.y) - co.y * d.x * d.y;
        float G = exp(power);
        float raw = xyzo.w * G;
        float alpha = min(ALPHA_MAX, raw);
        if (power <= 0.0 && alpha >= ALPHA_MIN) {
          float inv = 1.0 / (1.0 - alpha);
          float Ti = T * inv;
          float w = alpha * Ti;
          vec3 rgb = s_rgb[i].xyz;
          float dalpha = dot(gC.xyz, rgb * Ti - (accC + bgT) * inv) + gD * (xyzo.z * Ti - accD * inv) + gC.w * Tfinal * inv;
          for (uint c = 0u; c < FEAT_C; ++c) {
            float f = s_feat[i * FEAT_ARR + c];
            dalpha += gF[c] * (f * Ti - accF[c] * inv);
            vf[c] = w * gF[c];
            accF[c] += w * f;
          }
          accC += w * rgb;
          accD += w * xyzo.z;
          T = Ti;
          v[6] = w * gC.x;
          v[7] = w * gC.y;
          v[8] = w * gC.z;
          v[9] = w * gD;
          if (raw <= ALPHA_MAX) {
            float dpower = dalpha * alpha;
            v[5] = dalpha * G;
            v[0] = -dpower * (co.x * d.x + co.y * d.y);
            v[1] = -dpower * (co.z * d.y + co.y * d.x);
            v[2] = -0.5 * dpower * d.x * d.x;
            v[3] = -dpower * d.x * d.y;
            v[4] = -0.5 * dpower * d.y * d.y;
          }
        }
      }
      uint po = (i * NUM_SG + gl_SubgroupID) * V;
      for (uint k = 0u; k < GRAD2D_BASE; ++k) {
        float s = subgroupAdd(v[k]);
        if (subgroupElect()) s_part[po + k] = s;
      }
      for (uint c = 0u; c < FEAT_C; ++c) {
        float s = subgroupAdd(vf[c]);
        if (subgroupElect()) s_part[po + GRAD2D_BASE + c] = s;
      }
    }
    barrier();
    for (uint o = tid; o < cnt * V; o += 256u) {
      uint i = o / V, k = o - i * V;
      float sum = 0.0;
      for (uint sg = 0u; sg < NUM_SG; ++sg) sum += s_part[(i * NUM_SG + sg) * V + k];
      slots[s_slot[i] * V + k] = sum;
    }
  }
}
