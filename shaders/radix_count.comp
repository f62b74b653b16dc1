#version 450
// RadixCount: per block of keys, the histogram of one digit (RADIX_BITS bits). Integer counts: order-independent.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "radix_common.glsl"

layout(local_size_x_id = 0) in;
layout(binding = 0) uniform usamplerBuffer keys;  // texel fetches: branch-free gathers on llvmpipe
layout(std430, binding = 1) writeonly buffer Hist { uint block_hist[]; };  // [digit * nblocks + block]
layout(push_constant) uniform Push { RadixArgs args; };

shared uint s_hist[RADIX_BINS];

void main() {
  uint t = gl_LocalInvocationID.x, block = gl_WorkGroupID.x;
  for (uint d = t; d < RADIX_BINS; d += RADIX_THREADS) s_hist[d] = 0u;
  barrier();
  uint local[RADIX_BINS];
  for (uint d = 0u; d < RADIX_BINS; ++d) local[d] = 0u;
  uint first = block * RADIX_BLOCK + t * RADIX_PER_THREAD;
  for (uint i = 0u; i < RADIX_PER_THREAD; ++i) {
    uint idx = first + i;
    if (idx < args.n) local[(min(texelFetch(keys, int(idx)).x - args.base, args.top) >> args.shift) & (RADIX_BINS - 1u)]++;
  }
  for (uint d = 0u; d < RADIX_BINS; ++d)
    if (local[d] != 0u) atomicAdd(s_hist[d], local[d]);
  barrier();
  for (uint d = t; d < RADIX_BINS; d += RADIX_THREADS) block_hist[d * args.nblocks + block] = s_hist[d];
}
