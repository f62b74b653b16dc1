#version 450
// RasterizeToPixelsFwdSubgroup: the forward for CPU drivers (lavapipe). One workgroup per tile (8x8 or 16x16); a subgroup
// (one SIMD register of SG <= 16 lanes) owns a block of SG x COLS columns by PPT rows, a lane COLS columns SG apart; each subgroup
// walks the tile's depth-sorted list on its own, without shared memory or barriers, because on llvmpipe a load costs
// the same whether the lanes read one address or SG different ones (docs/architecture.md, "What a load costs on llvmpipe"). Each lane loads a different
// list entry, a ballot keeps the entries whose support box touches the subgroup's pixels, and only those are
// read by every lane (its id broadcast, its splat fetched again at that uniform address) and blended. Same outputs as
// rasterize_fwd.comp.
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_ballot : require
#extension GL_KHR_shader_subgroup_vote : require
#include "raster_layout.h"
#include "tile_cull.glsl"
#include "blend.glsl"
#include "loop_guard.glsl"

layout(local_size_x_id = 2) in;
layout(constant_id = 0) const uint FEAT_C = 0;
layout(constant_id = 1) const uint PPT = 1;       // rows per invocation
layout(constant_id = 2) const uint THREADS = 256;  // 256 / (PPT * COLS)
layout(constant_id = 3) const uint COLS = 1;       // columns per invocation, SG apart
layout(constant_id = 4) const uint TILE_PX = 8;     // binning tile size (8 or 16)
// 1 where a block is smaller than the binning tile: entries are then also tested against the block with the exact
// ellipse (the lists hold every entry of the tile; the support box alone lets more through, each a full pass).
layout(constant_id = 5) const uint BLOCK_TEST = 1;
// 1: the workgroups take the tiles listed in tile_list (SplatRasterizer's feature regions: one dispatch with the
// feature channels over the listed tiles, one without them over the others).
layout(constant_id = 6) const uint TILE_LIST = 0;
const uint NPX = PPT * COLS;                        // pixels per invocation: slot i = column (i / PPT), row (i % PPT)
const uint FEAT_ARR = FEAT_C + 1u;  // local arrays cannot have size 0

// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
// Read-only inputs are uniform texel buffers (branch-free gathers; storage-buffer loads are loops over the lanes).
layout(binding = RASTER_FWD_SPLATS) uniform samplerBuffer splat_texels;  // Splat2D as 3 vec4 per Gaussian
// Features as vec4 texels where C is a multiple of 4 (a quarter of the gathers), else one float per texel: the
// host creates the view with the matching format (SplatRasterizer::subgroupKernel).
layout(binding = RASTER_FWD_FEATURES) uniform samplerBuffer feature_texels;
const bool FEAT_VEC4 = FEAT_C % 4u == 0u;
layout(binding = RASTER_FWD_GAUSS) uniform usamplerBuffer list_gauss;
layout(std430, binding = RASTER_FWD_RANGES) readonly buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = RASTER_FWD_OUT_RGBT) writeonly buffer OutRgbT { vec4 out_rgbt[]; };
layout(std430, binding = RASTER_FWD_OUT_DEPTH) writeonly buffer OutDepth { float out_depth[]; };
layout(std430, binding = RASTER_FWD_OUT_FEATURES) writeonly buffer OutFeat { float out_feat[]; };
layout(std430, binding = RASTER_FWD_OUT_COUNT) writeonly buffer OutCount { uint out_count[]; };
layout(binding = RASTER_FWD_TILE_LIST) uniform usamplerBuffer tile_list;  // TILE_LIST: the count, then tile ids (ty * tiles_x + tx)
layout(std430, binding = RASTER_FWD_LOOP_STATUS) buffer LoopStatus { uint loop_status[]; };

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
  // Block of this subgroup: columns [bx, bx + SG * COLS), rows [by, by + PPT) of the tile.
  uint SG = gl_SubgroupSize, lane = gl_SubgroupInvocationID;
  uint segs = TILE_PX / (SG * COLS);
  uint bx = (gl_SubgroupID % segs) * SG * COLS, by = (gl_SubgroupID / segs) * PPT;
  vec2 rectLo = vec2(origin + uvec2(bx, by)) + 0.5;
  vec2 rectHi = rectLo + vec2(SG * COLS - 1u, PPT - 1u);
  float pfx[COLS];
  bool colIn[COLS];
  [[unroll]] for (uint c = 0u; c < COLS; ++c) {
    uint x = origin.x + bx + lane + c * SG;
    pfx[c] = float(x) + 0.5;
    colIn[c] = x < W;
  }

  float T[NPX], D[NPX];
  vec3 C[NPX];
  float F[NPX * FEAT_ARR];
  uint last[NPX];
  bool done[NPX];
  [[unroll]] for (uint i = 0u; i < NPX; ++i) {
    T[i] = 1.0;
    D[i] = 0.0;
    C[i] = vec3(0.0);
    last[i] = 0u;
    done[i] = !(colIn[i / PPT] && origin.y + by + i % PPT < H);
    [[unroll]] for (uint c = 0u; c < FEAT_ARR; ++c) F[i * FEAT_ARR + c] = 0.0;
  }

  for (uint base = range.x; base < range.y; base += SG) {
    bool all_done = true;
    [[unroll]] for (uint i = 0u; i < NPX; ++i) all_done = all_done && done[i];
    if (subgroupAll(all_done)) break;
    // Each lane loads one list entry of this chunk.
    uint l = base + lane;
    bool valid = l < range.y;
    uint g = valid ? texelFetch(list_gauss, int(l)).x : 0u;
    Splat2D s;
    s.xy_depth_opacity = texelFetch(splat_texels, int(3u * g));
    s.conic_radius = texelFetch(splat_texels, int(3u * g + 1u));
    s.rgb = texelFetch(splat_texels, int(3u * g + 2u));
    bool hit = valid && splatReachesBlock(s, rectLo, rectHi, BLOCK_TEST != 0u);
    uint m = subgroupBallot(hit).x;
    // do-while: llvmpipe runs a loop body once more with every lane off before leaving; checking at the end
    // spares that pass after the last hit (a chunk without hits still pays one masked pass in the if).
    if (m != 0u) do {
      uint k = findLSB(m);
      m &= m - 1u;
      // One broadcast (the Gaussian id) and three texel fetches at a uniform address: a broadcast is a loop over the
      // lanes per scalar, a fetch one gather.
      uint gk = subgroupBroadcast(g, k);
      vec4 xyzo = texelFetch(splat_texels, int(3u * gk));
      vec4 co4 = texelFetch(splat_texels, int(3u * gk + 1u));
      vec4 rgb4 = texelFetch(splat_texels, int(3u * gk + 2u));
      // Branch-free blend: every side of a divergent branch runs anyway, and a masked write costs a select per value; a pixel that takes no part gets alpha 0, which leaves T, C, D and F bit for bit as they were.
      // The exponent in base 2, factored per entry: power2 = qa dx^2 + qb dx dy + qc dy^2 = power * log2(e).
      const float L2E = 1.4426950408889634;
      float qa = -0.5 * L2E * co4.x, qb = -L2E * co4.y, qc = -0.5 * L2E * co4.z;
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
      [[unroll]] for (uint i = 0u; i < NPX; ++i) {
        float dx = xyzo.x - pfx[i / PPT];
        float dy = xyzo.y - (rectLo.y + float(i % PPT));
        float power = dx * (qa * dx + qb * dy) + qc * dy * dy;  // base 2
        float alpha = splatAlpha(xyzo.w * exp2(power));
        bool ok = !done[i] && !outsideSupport(dx, dy, co4.w, rgb4.w) && splatBlends(power, alpha);
        bool stop = ok && blendStops(T[i], alpha);
        done[i] = done[i] || stop;
        float a = ok && !stop ? alpha : 0.0;
        float w = a * T[i];
        C[i] += w * rgb4.xyz;
        D[i] += w * xyzo.z;
        [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) F[i * FEAT_ARR + c] += w * fk[c];
        T[i] = T[i] * (1.0 - a);
        last[i] = a > 0.0 ? base - range.x + k + 1u : last[i];
      }
    } while (m != 0u);
  }
  if (loopBudgetSpent((cam.dims.x >> 31) + 2u)) loop_status[LOOP_STATUS_FWD] = 1u;
  [[unroll]] for (uint i = 0u; i < NPX; ++i) {
    uint pxx = origin.x + bx + lane + (i / PPT) * SG, pxy = origin.y + by + i % PPT;
    if (pxx >= W || pxy >= H) continue;
    uint p = pxy * W + pxx;
    out_rgbt[p] = vec4(C[i] + T[i] * cam.background.xyz, T[i]);
    out_depth[p] = D[i];
    [[unroll]] for (uint c = 0u; c < FEAT_C; ++c) out_feat[p * FEAT_C + c] = F[i * FEAT_ARR + c];
    out_count[p] = last[i];
  }
}
