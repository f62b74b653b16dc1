#version 450
// ScatterTileKeys: the second half of the counting sort (CountTileKeys). Each block's keys go, in order, to their
// bin's offset for the block (the exclusive scan of the block histograms): a stable sort. Only the permutation is
// written (the key indices); the tile ranges come from the scan itself (TileRangesFromOffsets).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 8) in;
layout(binding = 0) uniform usamplerBuffer keys;
layout(binding = 1) uniform usamplerBuffer block_offsets;  // [bin * nblocks + block]
layout(std430, binding = 2) writeonly buffer Order { uint order[]; };  // sorted position -> key index
layout(push_constant) uniform Push { KernelArgs args; };  // n = keys, a = nblocks, b = bins

void main() {
  uint block = gl_GlobalInvocationID.x;
  if (block >= args.a) return;
  uint next[COUNTING_SORT_BINS];
  for (uint d = 0u; d < args.b; ++d) next[d] = texelFetch(block_offsets, int(d * args.a + block)).x;
  uint first = block * COUNTING_SORT_BLOCK, last = min(args.n, first + COUNTING_SORT_BLOCK);
  for (uint i = first; i < last; ++i) order[next[min(texelFetch(keys, int(i)).x, args.b - 1u)]++] = i;
}
