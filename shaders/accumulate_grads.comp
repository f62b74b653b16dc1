#version 450
// AccumulateSplatGrads: one invocation per Gaussian (depth order); sums its intersection slots in index order
// (NB block slots per intersection, written by the backward kernels).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 128) in;
layout(std430, binding = 0) readonly buffer SortedIds { uint sorted_ids[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(binding = 2) uniform samplerBuffer slots;  // texel fetches: branch-free gathers on llvmpipe
layout(std430, binding = 3) writeonly buffer Grad2d { vec4 grad2d[]; };  // [gaussian * V / 4 + k]
layout(push_constant) uniform Push { KernelArgs args; };  // n = gaussians, a = record stride V, b = NB

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= args.n) return;
  uint V4 = args.a / 4u;
  uint g = sorted_ids[i];
  uint b = offsets[i] * args.b, e = offsets[i + 1u] * args.b;
  for (uint k = 0u; k < V4; ++k) {
    vec4 sum = vec4(0.0);
    for (uint s = b; s < e; ++s) sum += texelFetch(slots, int(s * V4 + k));
    grad2d[g * V4 + k] = sum;
  }
}
