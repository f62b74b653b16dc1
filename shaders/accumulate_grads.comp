#version 450
// AccumulateSplatGrads: one invocation per Gaussian (depth order); sums its intersection slots in index order
// (NB block slots per intersection, written by the backward kernels).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 128) in;
layout(std430, binding = 0) readonly buffer SortedIds { uint sorted_ids[]; };
layout(std430, binding = 1) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 2) readonly buffer Slots { float slots[]; };
layout(std430, binding = 3) writeonly buffer Grad2d { float grad2d[]; };  // [gaussian * V + k]
layout(push_constant) uniform Push { KernelArgs args; };  // n = gaussians, a = V, b = NB

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= args.n) return;
  uint V = args.a;
  uint g = sorted_ids[i];
  uint b = offsets[i] * args.b, e = offsets[i + 1u] * args.b;
  for (uint k = 0u; k < V; ++k) {
    float sum = 0.0;
    for (uint s = b; s < e; ++s) sum += slots[s * V + k];
    grad2d[g * V + k] = sum;
  }
}
