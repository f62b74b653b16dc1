#version 450
// RasterizeToPixelsBwdSubgroup: the backward for CPU drivers (lavapipe), laid out like rasterize_fwd_subgroup.comp:
// a subgroup owns a block of SG x COLS columns by PPT rows of a tile (8x8: the whole tile) and walks the tile's list back to front
// on its own (no shared memory, no barriers), from the block's last contribution. Per chunk of SG list entries each lane loads one entry (the last entry in
// lane 0), a ballot keeps those whose support box touches the block before some pixel's last contribution, and each
// kept entry is read by every lane (as in the forward), back-propagated through the block's pixels and summed over them: over the PPT rows in
// registers, over the lanes with subgroupAdd (a fixed lane order). Lane k keeps entry k's sums and the chunk ends
// with every lane writing its entry's record to slot (entry * NB + block): AccumulateSplatGrads adds the NB blocks
// of a tile in index order, so the same inputs give the same bits.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "raster_layout.h"
#include "tile_cull.glsl"
#include "blend.glsl"
#include "loop_guard.glsl"

layout(local_size_x_id = 2) in;
layout(constant_id = 0) const uint FEAT_C = 0;
layout(constant_id = 1) const uint PPT = 16;      // rows per invocation
layout(constant_id = 2) const uint THREADS = 16;  // 256 / (PPT * COLS)
layout(constant_id = 3) const uint COLS = 1;      // columns per invocation, SG apart
layout(constant_id = 4) const uint TILE_PX = 8;     // binning tile size (8 or 16)
// 1 where a block is smaller than the binning tile: entries are then also tested against the block with the exact
// ellipse (the lists hold every entry of the tile; the support box alone lets more through, each a full pass).
layout(constant_id = 5) const uint BLOCK_TEST = 1;
// 0: the feature gradients reach only the features (the fields do not move the geometry), 1: also alpha.
layout(constant_id = 6) const uint FEATURES_TO_GEOMETRY = 1;
// 1: the workgroups take the tiles listed in tile_list (see rasterize_fwd_subgroup.comp).
layout(constant_id = 7) const uint TILE_LIST = 0;
// Feature channels of the slot records (FEAT_C, or the rasterizer's C in the kernel without features: zeros in the
// feature entries, so that AccumulateSplatGrads reads one layout for both dispatches of a render with regions).
layout(constant_id = 8) const uint SLOT_C = 0;
// 1: also the sums of |dL/dmean2d| of each pixel (record entries GRAD2D_ABS_MEAN2D, +1); 0: zeros there.
layout(constant_id = 9) const uint ABS_MEAN2D = 0;
// 0: the pixels' depth gradient is zero (the host's zeros), so the depth term's sum is skipped: each cross-lane sum
// is a loop over the lanes on llvmpipe (docs/perf.md). Its slot entry keeps the +0 the sum would give.
layout(constant_id = 10) const uint DEPTH_GRAD = 1;
const uint NPX = PPT * COLS;                       // pixels per invocation: slot i = column (i / PPT), row (i % PPT)
const uint FEAT_ARR = FEAT_C + 1u;
const uint V = GRAD2D_BASE + FEAT_C;
const uint V4 = gradStride(SLOT_C) / 4u;  // vec4s per record in the slots

// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
// Read-only inputs are uniform texel buffers, as in rasterize_fwd_subgroup.comp.
layout(binding = RASTER_BWD_SPLATS) uniform samplerBuffer splat_texels;  // Splat2D as 3 vec4 per Gaussian
// Features as vec4 texels where C is a multiple of 4 (a quarter of the gathers), else one float per texel: the
// host creates the view with the matching format (SplatRasterizer::subgroupKernel).
layout(binding = RASTER_BWD_FEATURES) uniform samplerBuffer feature_texels;
const bool FEAT_VEC4 = FEAT_C % 4u == 0u;
layout(binding = RASTER_BWD_SORTED_INDEX) uniform usamplerBuffer sorted_index;
layout(binding = RASTER_BWD_GAUSS) uniform usamplerBuffer list_gauss;
layout(std430, binding = RASTER_BWD_RANGES) readonly buffer Ranges { uvec2 ranges[]; };
layout(binding = RASTER_BWD_OUT_RGBT) uniform samplerBuffer out_rgbt;
layout(binding = RASTER_BWD_OUT_COUNT) uniform usamplerBuffer out_count;
layout(binding = RASTER_BWD_GRAD_RGBA) uniform samplerBuffer grad_rgba;  // dL/d(rgb), dL/d(alpha = 1 - T)
layout(binding = RASTER_BWD_GRAD_DEPTH) uniform samplerBuffer grad_depth;
layout(binding = RASTER_BWD_GRAD_FEATURES) uniform samplerBuffer grad_feat;
layout(std430, binding = RASTER_BWD_SLOTS) writeonly buffer Slots { vec4 slots[]; };  // [(intersection * NB + block) * V4 + k]
layout(binding = RASTER_BWD_TILE_LIST) uniform usamplerBuffer tile_list;  // TILE_LIST: the count, then tile ids (ty * tiles_x + tx)
layout(std430, binding = RASTER_BWD_LOOP_STATUS) buffer LoopStatus { uint loop_status[]; };

void main() {
  uvec2 tile = gl_WorkGroupID.xy;
  if (TILE_LIST != 0u) {
    uint slot = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
    if (slot >= texelFetch(tile_list, 0).x) return;
    uint id = texelFetch(tile_list, int(slot + 1u)).x;
    tile = uvec2(id % cam.dims.z, id / cam.dims.z);
  }
  uint W = cam.dims.x, H = cam.dims.y;
  uvec2 origin = tile * TILE_PX;
  uvec2 range = ranges[tile.y * cam.dims.z + tile.x];
  uint SG = gl_SubgroupSize, lane = gl_SubgroupInvocationID;
  uint segs = TILE_PX / (SG * COLS);
  uint NB = THREADS / SG;  // blocks (subgroups) per tile
  uint blk = gl_SubgroupID;
  uint bx = (blk % segs) * SG * COLS, by = (blk / segs) * PPT;
  vec2 rectLo = vec2(origin + uvec2(bx, by)) + 0.5;
  vec2 rectHi = rectLo + vec2(SG * COLS - 1u, PPT - 1u);
  float pfx[COLS];
  [[unroll]] for (uint c = 0u; c < COLS; ++c) pfx[c] = float(origin.x + bx + lane + c * SG) + 0.5;

  // Per-pixel state of this lane's NPX pixels. dL/d(alpha) of an entry is T q - S / (1 - alpha) with
  // q = dL/dC . rgb + dL/dD z + dL/dF . f (the entry's own terms) and S = the same sum over the entries behind it,
  // weighted by their w, plus the background's terms: one running scalar per pixel instead of the color, depth and
  // feature sums behind the entry (3 + 1 + C floats; the per-row arithmetic fell by a third).
  uint count[NPX];
  vec4 gC[NPX];
  float gD[NPX], T[NPX], S[NPX];
  float gF[NPX * FEAT_ARR];
  uint maxCount = 0u;
  vec3 bg0 = cam.background.xyz;
  [[unroll]] for (uint i = 0u; i < NPX; ++i) {
    uint pxx = origin.x + bx + lane + (i / PPT) * SG, pxy = origin.y + by + i % PPT;
    bool inside = pxx < W && pxy < H;
    uint p = inside ? pxy * W + pxx : 0u;
    float Tfinal = inside ? texelFetch(out_rgbt, int(p)).w : 1.0;
    count[i] = inside ? texelFetch(out_count, int(p)).x : 0u;
    gC[i] = inside ? texelFetch(grad_rgba, int(p)) : vec4(0.0);
    gD[i] = inside ? texelFetch(grad_depth, int(p)).x : 0.0;
    T[i] = Tfinal;
    // The background is seen through Tfinal (color Tfinal bg), and alpha = 1 - Tfinal: both lose an entry's share.
    S[i] = Tfinal * (dot(gC[i].xyz, bg0) - gC[i].w);
    [[unroll]] for (uint c = 0u; c < FEAT_ARR; ++c) gF[i * FEAT_ARR + c] = 0.0;
    if (inside)
      [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) gF[i * FEAT_ARR + c] = texelFetch(grad_feat, int(p * FEAT_C + c)).x;
    maxCount = max(maxCount, count[i]);
  }
  // The walk starts at the block's last contribution; the host zeroed the slots of the entries after it.
  uint total = min(range.y - range.x, subgroupMax(maxCount));
  for (uint done = 0u; done < total; done += SG) {
    // Lane i holds list position top - i: ballot bits in ascending order walk back to front.
    uint top = total - 1u - done;
    bool valid = done + lane < total;
    uint pos = valid ? top - lane : 0u;
    uint j = valid ? texelFetch(sorted_index, int(range.x + pos)).x : 0u;
    uint g = valid ? texelFetch(list_gauss, int(range.x + pos)).x : 0u;
    Splat2D s;
    s.xy_depth_opacity = texelFetch(splat_texels, int(3u * g));
    s.conic_radius = texelFetch(splat_texels, int(3u * g + 1u));
    s.rgb = texelFetch(splat_texels, int(3u * g + 2u));
    bool hit = valid && splatReachesBlock(s, rectLo, rectHi, BLOCK_TEST != 0u);
    uint m = subgroupBallot(hit).x;
    float mine[V4 * 4u];  // this lane's entry: its record summed over the block
    [[unroll]] for (uint k = 0u; k < V4 * 4u; ++k) mine[k] = 0.0;
    // do-while: llvmpipe runs a loop body once more with every lane off before leaving; checking at the end
    // spares that pass after the last hit (a chunk without hits still pays one masked pass in the if).
    if (m != 0u) do {
      uint k = findLSB(m);
      m &= m - 1u;
      // One broadcast (the Gaussian id) and three texel fetches at a uniform address (see the forward).
      uint pk = top - k;
      uint gk = subgroupBroadcast(g, k);
      vec4 xyzo = texelFetch(splat_texels, int(3u * gk));
      vec4 co4 = texelFetch(splat_texels, int(3u * gk + 1u));
      vec4 rgb4 = texelFetch(splat_texels, int(3u * gk + 2u));
      float v[GRAD2D_BASE];
      float vf[FEAT_ARR];
      [[unroll]] for (uint c = 0u; c < GRAD2D_BASE; ++c) v[c] = 0.0;
      [[unroll]] for (uint c = 0u; c < FEAT_ARR; ++c) vf[c] = 0.0;
      vec3 co = co4.xyz, rgb = rgb4.xyz;
      float fk[FEAT_ARR];  // the entry's features, fetched once for all rows
      if (FEAT_VEC4) {
        [[unroll]] for (uint c = 0u; c < FEAT_C / 4u; ++c) {
          vec4 f4 = texelFetch(feature_texels, int(gk * (FEAT_C / 4u) + c));
          fk[4u * c] = f4.x;
          fk[4u * c + 1u] = f4.y;
          fk[4u * c + 2u] = f4.z;
          fk[4u * c + 3u] = f4.w;
        }
      } else {
        [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) fk[c] = texelFetch(feature_texels, int(gk * FEAT_C + c)).x;
      }
      // The exponent in base 2 (see the forward); the gradient terms below are in natural units.
      const float L2E = 1.4426950408889634;
      float qa = -0.5 * L2E * co.x, qb = -L2E * co.y, qc = -0.5 * L2E * co.z;
      // Masked, not branch-free as in the forward: branch-free was slower in the 16-row layout (docs/perf.md).
      [[unroll]] for (uint i = 0u; i < NPX; ++i) {
        float dx = xyzo.x - pfx[i / PPT];
        float dy = xyzo.y - (rectLo.y + float(i % PPT));
        if (pk >= count[i] || outsideSupport(dx, dy, co4.w, rgb4.w)) continue;  // after the last contribution / outside
        float power = dx * (qa * dx + qb * dy) + qc * dy * dy;  // base 2: G = e^(natural power)
        float G = exp2(power);
        float raw = xyzo.w * G;
        float alpha = splatAlpha(raw);
        if (!splatBlends(power, alpha)) continue;
        float inv = 1.0 / (1.0 - alpha);
        float Ti = T[i] * inv;
        float w = alpha * Ti;
        vec4 g4 = gC[i];
        float q = dot(g4.xyz, rgb) + gD[i] * xyzo.z;
        [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) {
          float gf = gF[i * FEAT_ARR + c];
          if (FEATURES_TO_GEOMETRY != 0u) q += gf * fk[c];
          vf[c] += w * gf;
        }
        float dalpha = Ti * q - inv * S[i];
        S[i] += w * q;
        T[i] = Ti;
        v[6] += w * g4.x;
        v[7] += w * g4.y;
        v[8] += w * g4.z;
        if (DEPTH_GRAD != 0u) v[GRAD2D_DEPTH] += w * gD[i];
        if (!alphaClamped(raw)) {
          float dpower = dalpha * alpha;
          v[5] += dalpha * G;
          float gx = -dpower * (co.x * dx + co.y * dy), gy = -dpower * (co.z * dy + co.y * dx);
          v[0] += gx;
          v[1] += gy;
          if (ABS_MEAN2D != 0u) {
            v[GRAD2D_ABS_MEAN2D] += abs(gx);
            v[GRAD2D_ABS_MEAN2D + 1u] += abs(gy);
          }
          v[2] += -0.5 * dpower * dx * dx;
          v[3] += -dpower * dx * dy;
          v[4] += -0.5 * dpower * dy * dy;
        }
      }
      bool isK = lane == k;
      [[unroll]] for (uint c = 0u; c < (ABS_MEAN2D != 0u ? GRAD2D_BASE : GRAD2D_TERMS); ++c) {  // else mine's |mean2d| stay 0
        if (DEPTH_GRAD == 0u && c == GRAD2D_DEPTH) continue;
        float sum = subgroupAdd(v[c]);
        if (isK) mine[c] = sum;
      }
      [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) {
        float sum = subgroupAdd(vf[c]);
        if (isK) mine[GRAD2D_BASE + c] = sum;
      }
    } while (m != 0u);
    if (hit)  // entries without a hit in this block keep the zeros the host filled
      [[unroll]] for (uint c = 0u; c < V4; ++c)
        slots[(j * NB + blk) * V4 + c] = vec4(mine[4u * c], mine[4u * c + 1u], mine[4u * c + 2u], mine[4u * c + 3u]);
  }
  if (loopBudgetSpent((cam.dims.x >> 31) + 2u)) loop_status[LOOP_STATUS_BWD] = 1u;
}
