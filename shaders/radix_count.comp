#version 450
// RadixCount: per block of keys, the histogram of one digit (RADIX_BITS bits) and each invocation's exclusive offset
// within the block for every digit, so RadixScatter places its keys without counting them again (a second count
// would cost as much as this kernel). Integer counts: order-independent.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#include "raster_layout.h"
#include "radix_common.glsl"

layout(local_size_x_id = 0) in;
layout(binding = RADIX_COUNT_KEYS) uniform usamplerBuffer keys;  // texel fetches (llvmpipe: docs/architecture.md)
layout(std430, binding = RADIX_COUNT_BLOCK_HIST) writeonly buffer Hist { uint block_hist[]; };  // [digit * nblocks + block]
layout(std430, binding = RADIX_COUNT_THREAD_OFFSETS) writeonly buffer ThreadOffsets { uint thread_offsets[]; };  // [(block * BINS + digit) * THREADS + t]
layout(push_constant) uniform Push { RadixArgs args; };

shared uint s_counts[RADIX_BINS * RADIX_THREADS];  // [digit][invocation]

void main() {
  uint t = gl_LocalInvocationID.x, block = gl_WorkGroupID.x;
  uint local[RADIX_BINS];
  for (uint d = 0u; d < RADIX_BINS; ++d) local[d] = 0u;
  uint first = block * RADIX_BLOCK + t * RADIX_PER_THREAD;
  for (uint i = 0u; i < RADIX_PER_THREAD; ++i) {
    uint idx = first + i;
    if (idx < args.n) local[(min(texelFetch(keys, int(idx)).x - args.base, args.top) >> args.shift) & (RADIX_BINS - 1u)]++;
  }
  if (RADIX_ONE_SUBGROUP) {  // the block is one subgroup: its scans are subgroup operations (no shared memory)
    for (uint d = 0u; d < RADIX_BINS; ++d) {
      uint offset = subgroupExclusiveAdd(local[d]);
      thread_offsets[(block * RADIX_BINS + d) * RADIX_THREADS + t] = offset;
      if (t == RADIX_THREADS - 1u) block_hist[d * args.nblocks + block] = offset + local[d];
    }
    return;
  }
  // Else an exclusive scan of each digit's counts over the invocations, serially in shared memory.
  for (uint d = 0u; d < RADIX_BINS; ++d) s_counts[d * RADIX_THREADS + t] = local[d];
  barrier();
  for (uint d = t; d < RADIX_BINS; d += RADIX_THREADS) {
    uint sum = 0u;
    for (uint i = 0u; i < RADIX_THREADS; ++i) {
      uint c = s_counts[d * RADIX_THREADS + i];
      s_counts[d * RADIX_THREADS + i] = sum;
      sum += c;
    }
    block_hist[d * args.nblocks + block] = sum;
  }
  barrier();
  for (uint d = 0u; d < RADIX_BINS; ++d)
    thread_offsets[(block * RADIX_BINS + d) * RADIX_THREADS + t] = s_counts[d * RADIX_THREADS + t];
}
