#version 450
// ScatterTileKeys: the second half of the counting sort (CountTileKeys). Each block's keys go, in order, to their
// bin's offset for the block (the exclusive scan of the block histograms): a stable sort. Only the permutation is
// written (the key indices); the tile ranges come from the scan itself (TileRangesFromOffsets).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 8) in;
layout(binding = SCATTER_TILES_KEYS) uniform usamplerBuffer keys;
layout(binding = SCATTER_TILES_BLOCK_OFFSETS) uniform usamplerBuffer block_offsets;  // [bin * nblocks + block]
layout(std430, binding = SCATTER_TILES_ORDER) writeonly buffer Order { uint order[]; };  // sorted position -> key index
layout(push_constant) uniform Push { TileKeyArgs args; };

void main() {
  uint block = gl_GlobalInvocationID.x;
  if (block >= args.blocks) return;
  uint next[COUNTING_SORT_BINS];
  for (uint d = 0u; d < args.bins; ++d) next[d] = texelFetch(block_offsets, int(d * args.blocks + block)).x;
  uint first = block * COUNTING_SORT_BLOCK, last = min(args.keys, first + COUNTING_SORT_BLOCK);
  for (uint i = first; i < last; ++i) order[next[min(texelFetch(keys, int(i)).x, args.bins - 1u)]++] = i;
}
