#version 450
// CullCandidates: one invocation per CULL_CHUNK consecutive Gaussians. Bit b of masks[i] says whether Gaussian
// CULL_CHUNK * i + b may reach the image: in front of the near plane, opaque enough, and its support bounded from
// its largest scale overlapping the tile grid. A superset of what ProjectFwd keeps (its tests with margins), so
// ProjectFwd over these candidates only (ExpandCandidates lists them) gives every output it gives over all. On a
// CPU driver a subgroup runs the whole projection for all its lanes whatever each one's branch, and a room's view
// sees ~10% of its Gaussians (docs/perf.md).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "common.glsl"

layout(local_size_x = 64) in;
layout(push_constant) uniform CameraPush { RasterCamera cam; };
layout(binding = CULL_MEANS) uniform samplerBuffer means;  // one rgb32f texel per Gaussian (llvmpipe: docs/architecture.md)
layout(binding = CULL_LOG_SCALES) uniform samplerBuffer log_scales;  // the same
layout(binding = CULL_OPACITY) uniform samplerBuffer opacity_logits;
layout(std430, binding = CULL_MASKS) writeonly buffer Masks { uint masks[]; };

bool candidate(uint g) {
  vec3 m = texelFetch(means, int(g)).xyz;
  mat3 W = mat3(cam.viewmat);
  vec3 pc = W * m + cam.viewmat[3].xyz;
  if (!(pc.z > NEAR_PLANE * 0.999)) return false;  // ProjectFwd: pc.z > NEAR_PLANE
  if (!(sigmoid(texelFetch(opacity_logits, int(g)).x) >= ALPHA_MIN * 0.999)) return false;
  // ProjectFwd's rows T0, T1 of the projection's Jacobian times W. With Sigma = R S^2 R^T, v^T Sigma v <= s^2 |v|^2
  // (s the largest scale), so `ac` bounds the trace a + c of its 2D covariance plus sqrt(0.1), which bounds its
  // larger eigenvalue (lambda); its support half-extent is at most SIGMA_RADIUS sqrt(lambda), rounded up.
  float fx = cam.intrinsics.x, fy = cam.intrinsics.y, z = pc.z;
  float limx = FOV_CLAMP * 0.5 * float(cam.dims.x) / fx, limy = FOV_CLAMP * 0.5 * float(cam.dims.y) / fy;
  float tx = z * clamp(pc.x / z, -limx, limx), ty = z * clamp(pc.y / z, -limy, limy);
  vec3 wr2 = vec3(W[0][2], W[1][2], W[2][2]);
  vec3 T0 = (fx / z) * vec3(W[0][0], W[1][0], W[2][0]) - (fx * tx / (z * z)) * wr2;
  vec3 T1 = (fy / z) * vec3(W[0][1], W[1][1], W[2][1]) - (fy * ty / (z * z)) * wr2;
  vec3 l3 = texelFetch(log_scales, int(g)).xyz;
  float ls = max(l3.x, max(l3.y, l3.z));
  float s2 = exp(2.0 * ls);
  float ac = (dot(T0, T0) + dot(T1, T1)) * s2 + 2.0 * LOW_PASS + 0.32;
  float r = SIGMA_RADIUS * sqrt(ac) * 1.01 + 2.0;  // margins for rounding and ProjectFwd's ceil
  vec2 xy = vec2(fx * pc.x / z + cam.intrinsics.z, fy * pc.y / z + cam.intrinsics.w);
  vec2 grid = vec2(cam.dims.zw * TILE_SIZE);  // the 16x16 grid covers the small one
  // The tile rectangle of ProjectFwd is empty only where the box ends before 0 or starts past the grid (NaN: kept).
  return !(xy.x + r < 0.0 || xy.y + r < 0.0 || xy.x - r >= grid.x || xy.y - r >= grid.y);
}

void main() {
  uint i = gl_GlobalInvocationID.x, n = cam.counts.x;
  if (i * CULL_CHUNK >= n) return;
  uint mask = 0u;
  for (uint b = 0u; b < CULL_CHUNK; ++b) {
    uint g = i * CULL_CHUNK + b;
    if (g < n && candidate(g)) mask |= 1u << b;
  }
  masks[i] = mask;  // one store per CULL_CHUNK Gaussians
}
