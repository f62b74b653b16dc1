#version 450
// ScatterTileKeys: the second half of the counting sort (CountTileKeys). Each block's entries go, in order, to their
// bin's offset for the block (the exclusive scan of the block histograms): a stable sort. Written per sorted
// position: the entry's index (its gradient slot) and its Gaussian; the tile ranges come from the scan itself
// (TileRangesFromOffsets).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 8) in;
layout(binding = SCATTER_TILES_KEYS) uniform usamplerBuffer keys;
layout(binding = SCATTER_TILES_BLOCK_OFFSETS) uniform usamplerBuffer block_offsets;  // [bin * nblocks + block]
layout(std430, binding = SCATTER_TILES_ORDER) writeonly buffer Order { uint order[]; };  // sorted position -> entry index
layout(std430, binding = SCATTER_TILES_GAUSS) writeonly buffer ListGauss { uint list_gauss[]; };  // sorted position -> Gaussian
layout(push_constant) uniform Push { TileKeyArgs args; };

void main() {
  uint block = gl_GlobalInvocationID.x;
  if (block >= args.blocks) return;
  uint next[COUNTING_SORT_BINS];
  for (uint d = 0u; d < args.bins; ++d) next[d] = texelFetch(block_offsets, int(d * args.blocks + block)).x;
  uint first = block * COUNTING_SORT_BLOCK, last = min(args.keys, first + COUNTING_SORT_BLOCK);
  for (uint i = first; i < last; ++i) {
    uint k = texelFetch(keys, int(i)).x;
    uint dst = next[min(k >> ENTRY_TILE_SHIFT, args.bins - 1u)]++;
    order[dst] = i;
    list_gauss[dst] = k & ENTRY_GAUSS_MASK;
  }
}
