#version 450
// ProjectFwd: one invocation per Gaussian (CANDIDATES: per candidate of CullCandidates). EWA projection to a 2D splat, SH color, depth key, and the tiles it
// touches at 16x16 and, where cam.counts.w names it, at that smaller tile size (the host then picks the binning).
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "raster_layout.h"
#include "common.glsl"
#include "tile_cull.glsl"

layout(local_size_x = 128) in;
// CANDIDATES: invocation i < cam.counts.x takes Gaussian candidates[i] (in index order) and writes its depth key at i
// (the depth sort's input); the host has zeroed every tile count before.
layout(constant_id = 0) const bool CANDIDATES = false;
// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
layout(binding = PROJECT_FWD_MEANS) uniform samplerBuffer means;  // inputs as texel buffers: see sh_texels
layout(binding = PROJECT_FWD_LOG_SCALES) uniform samplerBuffer log_scales;
layout(binding = PROJECT_FWD_QUATS) uniform samplerBuffer quats4;  // one vec4 per Gaussian
layout(binding = PROJECT_FWD_OPACITY) uniform samplerBuffer opacity_logits;
// SH as a uniform texel buffer of vec4 (12 per Gaussian), like the other inputs (docs/architecture.md, "What a load costs on llvmpipe").
layout(binding = PROJECT_FWD_SH) uniform samplerBuffer sh_texels;
layout(std430, binding = PROJECT_FWD_SPLATS) writeonly buffer SplatBuf { Splat2D splats[]; };
layout(std430, binding = PROJECT_FWD_TILE_COUNTS) writeonly buffer CountBuf { uint tile_counts[]; };  // 16x16 tiles touched
layout(std430, binding = PROJECT_FWD_DEPTH_KEYS) writeonly buffer KeyBuf { uint depth_keys[]; };
layout(std430, binding = PROJECT_FWD_SMALL_TILE_COUNTS) writeonly buffer SmallCountBuf { uint small_tile_counts[]; };  // small tiles touched
// Intersections in all at 16x16 and at the small size, and the smallest and largest depth key of the visible
// Gaussians (the host sets 0, 0, ~0, 0; integer sums and min / max: order-independent).
layout(std430, binding = PROJECT_FWD_TOTALS) buffer Totals { uint totals[]; };  // TOTALS_SLOTS copies of 5
layout(binding = PROJECT_FWD_CANDIDATES) uniform usamplerBuffer candidates;  // CANDIDATES only

// Projects Gaussian g; false when it is culled (behind the near plane, degenerate, transparent or off-screen).
bool project(uint g, out Splat2D sp, out uint touched, out uint touchedSmall) {
  touched = 0u;
  touchedSmall = 0u;
  vec3 m = vec3(texelFetch(means, int(3u * g)).x, texelFetch(means, int(3u * g + 1u)).x, texelFetch(means, int(3u * g + 2u)).x);
  mat3 W = mat3(cam.viewmat);
  vec3 pc = W * m + cam.viewmat[3].xyz;
  if (!(pc.z > NEAR_PLANE)) return false;  // also rejects NaN

  vec4 q = texelFetch(quats4, int(g));
  q = q / length(q);
  mat3 R = quatToMat(q);
  vec3 s = exp(vec3(texelFetch(log_scales, int(3u * g)).x, texelFetch(log_scales, int(3u * g + 1u)).x,
                    texelFetch(log_scales, int(3u * g + 2u)).x));
  mat3 M = mat3(R[0] * s.x, R[1] * s.y, R[2] * s.z);
  mat3 Sigma = M * transpose(M);

  float fx = cam.intrinsics.x, fy = cam.intrinsics.y;
  float W_ = float(cam.dims.x), H_ = float(cam.dims.y);
  float limx = FOV_CLAMP * 0.5 * W_ / fx, limy = FOV_CLAMP * 0.5 * H_ / fy;
  float z = pc.z;
  float tx = z * clamp(pc.x / z, -limx, limx);
  float ty = z * clamp(pc.y / z, -limy, limy);
  // Rows of T = J W, with J = [[fx/z, 0, -fx tx/z^2], [0, fy/z, -fy ty/z^2]].
  vec3 wr0 = vec3(W[0][0], W[1][0], W[2][0]);
  vec3 wr1 = vec3(W[0][1], W[1][1], W[2][1]);
  vec3 wr2 = vec3(W[0][2], W[1][2], W[2][2]);
  vec3 T0 = (fx / z) * wr0 - (fx * tx / (z * z)) * wr2;
  vec3 T1 = (fy / z) * wr1 - (fy * ty / (z * z)) * wr2;
  vec3 ST0 = Sigma * T0, ST1 = Sigma * T1;
  float a = dot(T0, ST0) + LOW_PASS;
  float b = dot(T0, ST1);
  float c = dot(T1, ST1) + LOW_PASS;
  float det = a * c - b * b;
  if (!(det > 0.0)) return false;
  vec3 conic = vec3(c / det, -b / det, a / det);
  vec2 xy = vec2(fx * pc.x / z + cam.intrinsics.z, fy * pc.y / z + cam.intrinsics.w);
  float mid = 0.5 * (a + c);
  float lambda = mid + sqrt(max(0.1, mid * mid - det));
  float radius = ceil(SIGMA_RADIUS * sqrt(lambda));

  // Support box: the 3-sigma square (the 3DGS convention) cut by the box of the ellipse where alpha >= 1/255, i.e.
  // d^T conic d <= 2 ln(opacity / ALPHA_MIN), with half-extents sqrt(2 ln(.) * cov_xx), sqrt(2 ln(.) * cov_yy) (one
  // pixel of margin keeps float rounding safe). The rasterizers test every pixel against this box, so which pixels
  // a splat reaches does not depend on the tile size.
  float opacity = sigmoid(texelFetch(opacity_logits, int(g)).x);
  if (!(opacity >= ALPHA_MIN)) return false;
  float level = alphaLevel(opacity);
  vec2 ext = min(vec2(radius), sqrt(level * vec2(a, c)) + 1.0);
  uvec4 r16 = tileRect(xy, ext, TILE_SIZE, cam.dims.x, cam.dims.y);
  if (r16.z <= r16.x || r16.w <= r16.y) return false;

  float Y[16];
  uint degree = cam.counts.y;
  vec3 dir = normalize(m - cameraCenter(cam.viewmat));
  shBasis(dir, degree, Y);
  vec3 rgb = vec3(0.5);
  uint nk = (degree + 1u) * (degree + 1u);
  for (uint q = 0u; q < 4u; ++q) {  // three texels hold four rgb coefficients; Y is zero above the degree
    if (4u * q >= nk) continue;
    int t = int(g * 12u + 3u * q);
    vec4 a = texelFetch(sh_texels, t), b = texelFetch(sh_texels, t + 1), c = texelFetch(sh_texels, t + 2);
    rgb += Y[4u * q] * a.xyz + Y[4u * q + 1u] * vec3(a.w, b.xy) + Y[4u * q + 2u] * vec3(b.zw, c.x) + Y[4u * q + 3u] * c.yzw;
  }
  rgb = max(rgb, vec3(0.0));

  sp.xy_depth_opacity = vec4(xy, z, opacity);
  sp.conic_radius = vec4(conic, ext.x);
  sp.rgb = vec4(rgb, ext.y);
  const RowCull cull = rowCullOf(sp, level);
  touched = tilesTouched(cull, r16, TILE_SIZE, cam.dims.xy);
  uint small = cam.counts.w;
  if (small != 0u) touchedSmall = tilesTouched(cull, tileRect(xy, ext, small, cam.dims.x, cam.dims.y), small, cam.dims.xy);
  return touched > 0u;
}

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= cam.counts.x) return;
  uint g = CANDIDATES ? texelFetch(candidates, int(i)).x : i;
  Splat2D sp;
  uint touched, touchedSmall;
  // Each output is written once (buffer stores cost a loop over the lanes on CPU drivers).
  bool visible = project(g, sp, touched, touchedSmall);
  tile_counts[g] = visible ? touched : 0u;
  if (cam.counts.w != 0u) small_tile_counts[g] = visible ? touchedSmall : 0u;  // read only when 8x8 may be picked
  // Summed over the subgroup first: one atomic per subgroup, into the workgroup's copy of the totals (TOTALS_SLOTS:
  // atomics on one address from both cores of a CPU driver contend for its cache line).
  uint sum16 = subgroupAdd(visible ? touched : 0u), sumSmall = subgroupAdd(visible ? touchedSmall : 0u);
  uint visibleCount = subgroupAdd(visible ? 1u : 0u);
  uint key = floatBitsToUint(sp.xy_depth_opacity.z);
  uint keyMin = subgroupMin(visible ? key : 0xFFFFFFFFu), keyMax = subgroupMax(visible ? key : 0u);
  if (subgroupElect()) {  // identity values where no lane is visible
    uint t = (gl_WorkGroupID.x % TOTALS_SLOTS) * TOTALS_STRIDE;
    atomicAdd(totals[t], sum16);
    atomicAdd(totals[t + 1u], sumSmall);
    atomicMin(totals[t + 2u], keyMin);
    atomicMax(totals[t + 3u], keyMax);
    atomicAdd(totals[t + 4u], visibleCount);
  }
  depth_keys[i] = visible ? floatBitsToUint(sp.xy_depth_opacity.z) : 0xFFFFFFFFu;  // z > 0 orders like its bits
  if (visible) splats[g] = sp;
}
