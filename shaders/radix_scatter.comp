#version 450
// RadixScatter: stable scatter of one digit (RADIX_BITS bits). Each invocation owns 8 consecutive keys; its offset within
// the block is the exclusive scan of the per-invocation digit counts, so equal digits keep their order. The first
// pass of a sort takes the key indices as values (the permutation), so nobody writes an identity array.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "radix_common.glsl"

layout(local_size_x_id = 0) in;
layout(binding = 0) uniform usamplerBuffer keys_in;  // texel fetches: branch-free gathers on llvmpipe
layout(binding = 1) uniform usamplerBuffer vals_in;
layout(std430, binding = 2) readonly buffer Offsets { uint block_offsets[]; };  // exclusive scan of block_hist
layout(std430, binding = 3) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, binding = 4) writeonly buffer ValsOut { uint vals_out[]; };
layout(push_constant) uniform Push { RadixArgs args; };

shared uint s_counts[RADIX_BINS * RADIX_THREADS];  // [digit][thread]

void main() {
  uint t = gl_LocalInvocationID.x, block = gl_WorkGroupID.x;
  uint first = block * RADIX_BLOCK + t * RADIX_PER_THREAD;
  uint local[RADIX_BINS];
  for (uint d = 0u; d < RADIX_BINS; ++d) local[d] = 0u;
  for (uint i = 0u; i < RADIX_PER_THREAD; ++i) {
    uint idx = first + i;
    if (idx < args.n) local[(min(texelFetch(keys_in, int(idx)).x - args.base, args.top) >> args.shift) & (RADIX_BINS - 1u)]++;
  }
  for (uint d = 0u; d < RADIX_BINS; ++d) s_counts[d * RADIX_THREADS + t] = local[d];
  barrier();
  for (uint d = t; d < RADIX_BINS; d += RADIX_THREADS) {  // exclusive scan of one digit's counts over the invocations
    uint sum = block_offsets[d * args.nblocks + block];
    for (uint i = 0u; i < RADIX_THREADS; ++i) {
      uint c = s_counts[d * RADIX_THREADS + i];
      s_counts[d * RADIX_THREADS + i] = sum;
      sum += c;
    }
  }
  barrier();
  for (uint d = 0u; d < RADIX_BINS; ++d) local[d] = s_counts[d * RADIX_THREADS + t];
  for (uint i = 0u; i < RADIX_PER_THREAD; ++i) {
    uint idx = first + i;
    if (idx < args.n) {
      uint k = texelFetch(keys_in, int(idx)).x;
      uint d = (min(k - args.base, args.top) >> args.shift) & (RADIX_BINS - 1u);
      uint dst = local[d]++;
      keys_out[dst] = k;
      vals_out[dst] = args.identity != 0u ? idx : texelFetch(vals_in, int(idx)).x;  // first pass: no value array to read
    }
  }
}
