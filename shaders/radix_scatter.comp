#version 450
// RadixScatter: stable scatter of one digit (RADIX_BITS bits). Each invocation owns RADIX_PER_THREAD consecutive
// keys; each digit's destination starts at the block's offset (the exclusive scan of the block histograms) plus the
// invocation's offset within the block (RadixCount), so equal digits keep their order. The first pass of a sort
// takes the key indices as values (the permutation), so nobody writes an identity array.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "radix_common.glsl"

layout(local_size_x_id = 0) in;
// Inputs as texel buffers (docs/architecture.md, "What a load costs on llvmpipe").
layout(binding = RADIX_SCATTER_KEYS_IN) uniform usamplerBuffer keys_in;
layout(binding = RADIX_SCATTER_VALS_IN) uniform usamplerBuffer vals_in;
layout(binding = RADIX_SCATTER_BLOCK_OFFSETS) uniform usamplerBuffer block_offsets;   // [digit * nblocks + block]
layout(binding = RADIX_SCATTER_THREAD_OFFSETS) uniform usamplerBuffer thread_offsets;  // [(block * BINS + digit) * THREADS + t]
layout(std430, binding = RADIX_SCATTER_KEYS_OUT) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, binding = RADIX_SCATTER_VALS_OUT) writeonly buffer ValsOut { uint vals_out[]; };
layout(push_constant) uniform Push { RadixArgs args; };

void main() {
  uint t = gl_LocalInvocationID.x, block = gl_WorkGroupID.x;
  uint first = block * RADIX_BLOCK + t * RADIX_PER_THREAD;
  uint local[RADIX_BINS];
  for (uint d = 0u; d < RADIX_BINS; ++d)
    local[d] = texelFetch(block_offsets, int(d * args.nblocks + block)).x +
               texelFetch(thread_offsets, int((block * RADIX_BINS + d) * RADIX_THREADS + t)).x;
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
