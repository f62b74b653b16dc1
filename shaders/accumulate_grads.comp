#version 450
// AccumulateSplatGrads: one invocation per Gaussian (depth order); sums its intersection slots in index order
// (NB block slots per intersection, written by the backward kernels).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 128) in;
// Inputs as texel buffers (docs/architecture.md, "What a load costs on llvmpipe").
layout(binding = ACCUMULATE_SORTED_IDS) uniform usamplerBuffer sorted_ids;
layout(binding = ACCUMULATE_OFFSETS) uniform usamplerBuffer offsets;
layout(binding = ACCUMULATE_SLOTS) uniform samplerBuffer slots;
layout(std430, binding = ACCUMULATE_GRAD2D) writeonly buffer Grad2d { vec4 grad2d[]; };  // [gaussian * V / 4 + k]
layout(push_constant) uniform Push { AccumulateArgs args; };

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= args.gaussians) return;
  uint V4 = args.recordFloats / 4u;
  uint g = texelFetch(sorted_ids, int(i)).x;
  uint b = texelFetch(offsets, int(i)).x * args.blocks, e = texelFetch(offsets, int(i + 1u)).x * args.blocks;
  for (uint k = 0u; k < V4; ++k) {
    vec4 sum = vec4(0.0);
    for (uint s = b; s < e; ++s) sum += texelFetch(slots, int(s * V4 + k));
    grad2d[g * V4 + k] = sum;
  }
}
