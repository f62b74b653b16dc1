#version 450
// ProjectBwd: one invocation per Gaussian (INDIRECT: per visible one). Chain rule from the screen-space gradient record (mean2d, conic,
// opacity, rgb, depth, features) to means, log-scales, quaternions, opacity logits, SH coefficients, features.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "common.glsl"

layout(local_size_x = 128) in;
// INDIRECT: invocation i takes Gaussian visible_ids[i], i < cam.counts.x (the visible ones: CompactVisible's list in
// index order, or the head of the depth order);
// the host has zeroed the others' gradients. Where a view sees few of the Gaussians (a room: ~10%), a subgroup of
// the direct kernel that holds one visible Gaussian runs the whole chain rule for all its lanes, and the others
// store zeros one lane at a time.
layout(constant_id = 0) const bool INDIRECT = false;
// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
// Inputs are uniform texel buffers (docs/architecture.md, "What a load costs on llvmpipe").
layout(binding = PROJECT_BWD_MEANS) uniform samplerBuffer means;
layout(binding = PROJECT_BWD_LOG_SCALES) uniform samplerBuffer log_scales;
layout(binding = PROJECT_BWD_QUATS) uniform samplerBuffer quats4;        // one vec4 per Gaussian
layout(binding = PROJECT_BWD_OPACITY) uniform samplerBuffer opacity_logits;
layout(binding = PROJECT_BWD_SH) uniform samplerBuffer sh4;           // 12 vec4 = 16 x rgb per Gaussian
layout(binding = PROJECT_BWD_TILE_COUNTS) uniform usamplerBuffer tile_counts;
layout(binding = PROJECT_BWD_GRAD2D) uniform samplerBuffer grad2d;        // gradStride(C) / 4 vec4 per Gaussian
layout(binding = PROJECT_BWD_VISIBLE_IDS) uniform usamplerBuffer visible_ids;  // INDIRECT only
layout(std430, binding = PROJECT_BWD_GRAD_MEANS) writeonly buffer GMeans { float g_means[]; };
layout(std430, binding = PROJECT_BWD_GRAD_LOG_SCALES) writeonly buffer GScales { float g_log_scales[]; };
layout(std430, binding = PROJECT_BWD_GRAD_QUATS) writeonly buffer GQuats { vec4 g_quats4[]; };
layout(std430, binding = PROJECT_BWD_GRAD_OPACITY) writeonly buffer GOpacity { float g_opacity_logits[]; };
// dL/d(rgb) after the clamp at 0: the host multiplies it by the SH basis (SplatRasterizer::downloadGrads), which
// stores and reads back 3 floats per Gaussian instead of 48.
layout(std430, binding = PROJECT_BWD_GRAD_RGB) writeonly buffer GRgb { float g_rgb_out[]; };
layout(std430, binding = PROJECT_BWD_GRAD_FEATURES) writeonly buffer GFeat { float g_features[]; };

// SH coefficients, quaternions and gradient records are moved as vec4 (their layouts are vec4-aligned).

// d(sum_c grgb_c * sum_k Y_k(d) sh_kc) / d(d) for the SH coefficients shc of one Gaussian.
vec3 shDirGrad(vec3 d, uint degree, vec3 shc[16], vec3 grgb) {
  if (degree < 1u) return vec3(0.0);
  float c[16];
  for (uint k = 0u; k < 16u; ++k) c[k] = dot(grgb, shc[k]);
  float x = d.x, y = d.y, z = d.z;
  vec3 r = vec3(-SH_C1 * c[3], -SH_C1 * c[1], SH_C1 * c[2]);
  if (degree < 2u) return r;
  r.x += SH_C2[0] * y * c[4] - 2.0 * SH_C2[2] * x * c[6] + SH_C2[3] * z * c[7] + 2.0 * SH_C2[4] * x * c[8];
  r.y += SH_C2[0] * x * c[4] + SH_C2[1] * z * c[5] - 2.0 * SH_C2[2] * y * c[6] - 2.0 * SH_C2[4] * y * c[8];
  r.z += SH_C2[1] * y * c[5] + 4.0 * SH_C2[2] * z * c[6] + SH_C2[3] * x * c[7];
  if (degree < 3u) return r;
  float xx = x * x, yy = y * y, zz = z * z;
  r.x += 6.0 * SH_C3[0] * x * y * c[9] + SH_C3[1] * y * z * c[10] - 2.0 * SH_C3[2] * x * y * c[11] -
         6.0 * SH_C3[3] * x * z * c[12] + SH_C3[4] * (4.0 * zz - 3.0 * xx - yy) * c[13] + 2.0 * SH_C3[5] * x * z * c[14] +
         SH_C3[6] * (3.0 * xx - 3.0 * yy) * c[15];
  r.y += SH_C3[0] * (3.0 * xx - 3.0 * yy) * c[9] + SH_C3[1] * x * z * c[10] + SH_C3[2] * (4.0 * zz - xx - 3.0 * yy) * c[11] -
         6.0 * SH_C3[3] * y * z * c[12] - 2.0 * SH_C3[4] * x * y * c[13] - 2.0 * SH_C3[5] * y * z * c[14] -
         6.0 * SH_C3[6] * x * y * c[15];
  r.z += SH_C3[1] * x * y * c[10] + 8.0 * SH_C3[2] * y * z * c[11] + SH_C3[3] * (6.0 * zz - 3.0 * xx - 3.0 * yy) * c[12] +
         8.0 * SH_C3[4] * x * z * c[13] + SH_C3[5] * (xx - yy) * c[14];
  return r;
}

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= cam.counts.x) return;
  uint g = INDIRECT ? texelFetch(visible_ids, int(i)).x : i;
  uint C = cam.counts.z;
  uint V4 = gradStride(C) / 4u;
  uint degree = cam.counts.y;
  // Every output is written once (buffer stores cost a loop over the lanes on CPU drivers).
  if (texelFetch(tile_counts, int(g)).x == 0u) {
    for (uint k = 0u; k < 3u; ++k) { g_means[3u * g + k] = 0.0; g_log_scales[3u * g + k] = 0.0; }
    g_quats4[g] = vec4(0.0);
    g_opacity_logits[g] = 0.0;
    for (uint k = 0u; k < 3u; ++k) g_rgb_out[3u * g + k] = 0.0;
    for (uint c = 0u; c < C; ++c) g_features[g * C + c] = 0.0;
    return;
  }
  float rec[GRAD2D_BASE];  // the first three vec4 of the record: mean2d, conic, opacity, rgb, depth, |mean2d|
  for (uint k = 0u; k < GRAD2D_BASE / 4u; ++k) {
    vec4 r = texelFetch(grad2d, int(g * V4 + k));
    for (uint j = 0u; j < 4u; ++j) rec[4u * k + j] = r[j];
  }
  for (uint c = 0u; c < C; ++c) {
    uint f = GRAD2D_BASE + c;
    g_features[g * C + c] = texelFetch(grad2d, int(g * V4 + f / 4u))[f % 4u];
  }
  vec2 g_xy = vec2(rec[0], rec[1]);
  vec3 g_conic = vec3(rec[2], rec[3], rec[4]);
  float g_op = rec[5];
  vec3 g_rgb = vec3(rec[6], rec[7], rec[8]);
  float g_z = rec[9];

  // ---- recompute the forward quantities ----
  vec3 m = vec3(texelFetch(means, int(3u * g)).x, texelFetch(means, int(3u * g + 1u)).x, texelFetch(means, int(3u * g + 2u)).x);
  mat3 W = mat3(cam.viewmat);
  vec3 pc = W * m + cam.viewmat[3].xyz;
  vec4 qraw = texelFetch(quats4, int(g));
  float qlen = length(qraw);
  vec4 q = qraw / qlen;
  mat3 R = quatToMat(q);
  vec3 s = exp(vec3(texelFetch(log_scales, int(3u * g)).x, texelFetch(log_scales, int(3u * g + 1u)).x,
                    texelFetch(log_scales, int(3u * g + 2u)).x));
  mat3 M = mat3(R[0] * s.x, R[1] * s.y, R[2] * s.z);
  mat3 Sigma = M * transpose(M);
  float fx = cam.intrinsics.x, fy = cam.intrinsics.y;
  float limx = FOV_CLAMP * 0.5 * float(cam.dims.x) / fx, limy = FOV_CLAMP * 0.5 * float(cam.dims.y) / fy;
  float z = pc.z;
  float ux = pc.x / z, uy = pc.y / z;
  float cx_ = clamp(ux, -limx, limx), cy_ = clamp(uy, -limy, limy);
  bool clampedX = ux != cx_, clampedY = uy != cy_;
  float tx = z * cx_, ty = z * cy_;
  vec3 wr0 = vec3(W[0][0], W[1][0], W[2][0]);
  vec3 wr1 = vec3(W[0][1], W[1][1], W[2][1]);
  vec3 wr2 = vec3(W[0][2], W[1][2], W[2][2]);
  float z2 = z * z, z3 = z2 * z;
  vec3 T0 = (fx / z) * wr0 - (fx * tx / z2) * wr2;
  vec3 T1 = (fy / z) * wr1 - (fy * ty / z2) * wr2;
  vec3 ST0 = Sigma * T0, ST1 = Sigma * T1;
  float a = dot(T0, ST0) + LOW_PASS, b = dot(T0, ST1), c = dot(T1, ST1) + LOW_PASS;
  float det = a * c - b * b;
  vec3 conic = vec3(c / det, -b / det, a / det);

  // ---- opacity ----
  float op = sigmoid(texelFetch(opacity_logits, int(g)).x);
  g_opacity_logits[g] = g_op * op * (1.0 - op);

  // ---- color (SH) ----
  vec3 v = m - cameraCenter(cam.viewmat);
  float vlen = length(v);
  vec3 dir = v / vlen;
  float Y[16];
  shBasis(dir, degree, Y);
  uint nk = (degree + 1u) * (degree + 1u);
  // The coefficients are loaded once, into a fixed-size array with constant indices (registers, not memory).
  float c48[48];
  for (uint k = 0u; k < 12u; ++k) {
    vec4 v = (4u * k < 3u * nk) ? texelFetch(sh4, int(g * 12u + k)) : vec4(0.0);
    for (uint j = 0u; j < 4u; ++j) c48[4u * k + j] = 4u * k + j < 3u * nk ? v[j] : 0.0;
  }
  vec3 shc[16];
  vec3 rgb = vec3(0.5);
  for (uint k = 0u; k < 16u; ++k) {
    shc[k] = vec3(c48[3u * k], c48[3u * k + 1u], c48[3u * k + 2u]);
    rgb += Y[k] * shc[k];
  }
  g_rgb *= vec3(greaterThan(rgb, vec3(0.0)));
  for (uint k = 0u; k < 3u; ++k) g_rgb_out[3u * g + k] = g_rgb[k];
  vec3 g_dir = shDirGrad(dir, degree, shc, g_rgb);
  vec3 g_m = (g_dir - dir * dot(dir, g_dir)) / vlen;

  // ---- conic -> 2D covariance ----
  mat2 K = mat2(conic.x, conic.y, conic.y, conic.z);
  mat2 GK = mat2(g_conic.x, 0.5 * g_conic.y, 0.5 * g_conic.y, g_conic.z);
  mat2 GS2 = -(K * GK * K);
  float ga = GS2[0][0], gbb = GS2[0][1] + GS2[1][0], gc = GS2[1][1];

  // ---- 2D covariance -> T = J W and the 3D covariance ----
  mat3 GS3 = ga * outerProduct(T0, T0) + 0.5 * gbb * (outerProduct(T0, T1) + outerProduct(T1, T0)) + gc * outerProduct(T1, T1);
  vec3 gT0 = 2.0 * ga * ST0 + gbb * ST1;
  vec3 gT1 = gbb * ST0 + 2.0 * gc * ST1;

  vec3 g_pc = vec3(0.0);
  g_pc.z += dot(gT0, -(fx / z2) * wr0 + (2.0 * fx * tx / z3) * wr2) + dot(gT1, -(fy / z2) * wr1 + (2.0 * fy * ty / z3) * wr2);
  float g_tx = dot(gT0, -(fx / z2) * wr2);
  float g_ty = dot(gT1, -(fy / z2) * wr2);
  if (clampedX) g_pc.z += g_tx * cx_; else g_pc.x += g_tx;
  if (clampedY) g_pc.z += g_ty * cy_; else g_pc.y += g_ty;
  // mean2d = (fx x / z + cx, fy y / z + cy)
  g_pc.x += g_xy.x * fx / z;
  g_pc.y += g_xy.y * fy / z;
  g_pc.z += -g_xy.x * fx * pc.x / z2 - g_xy.y * fy * pc.y / z2;
  g_pc.z += g_z;
  g_m += transpose(W) * g_pc;

  // ---- 3D covariance -> scale and rotation ----
  mat3 GM = 2.0 * GS3 * M;
  mat3 GR = mat3(GM[0] * s.x, GM[1] * s.y, GM[2] * s.z);
  vec3 g_s = vec3(dot(GM[0], R[0]), dot(GM[1], R[1]), dot(GM[2], R[2]));
  vec3 g_ls = g_s * s;
  float w = q.x, x = q.y, y = q.z, zq = q.w;
  // GR[j][i] = dL/dR_ij
  float R00 = GR[0][0], R01 = GR[1][0], R02 = GR[2][0];
  float R10 = GR[0][1], R11 = GR[1][1], R12 = GR[2][1];
  float R20 = GR[0][2], R21 = GR[1][2], R22 = GR[2][2];
  vec4 g_qn;
  g_qn.x = 2.0 * (-zq * R01 + y * R02 + zq * R10 - x * R12 - y * R20 + x * R21);
  g_qn.y = 2.0 * (y * R01 + zq * R02 + y * R10 - 2.0 * x * R11 - w * R12 + zq * R20 + w * R21 - 2.0 * x * R22);
  g_qn.z = 2.0 * (-2.0 * y * R00 + x * R01 + w * R02 + x * R10 + zq * R12 - w * R20 + zq * R21 - 2.0 * y * R22);
  g_qn.w = 2.0 * (-2.0 * zq * R00 - w * R01 + x * R02 + w * R10 - 2.0 * zq * R11 + y * R12 + x * R20 + y * R21);
  vec4 g_q = (g_qn - q * dot(q, g_qn)) / qlen;

  for (uint k = 0u; k < 3u; ++k) { g_means[3u * g + k] = g_m[k]; g_log_scales[3u * g + k] = g_ls[k]; }
  g_quats4[g] = g_q;
}
