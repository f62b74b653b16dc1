#version 450
// CountTileKeys: the first half of a one-pass stable counting sort of the tile entries (at most COUNTING_SORT_BINS
// tile ids, the padding id included; EmitIntersections packed each as tile id << ENTRY_TILE_SHIFT | Gaussian). One
// invocation per block of COUNTING_SORT_BLOCK consecutive entries: its histogram in a private array, written as
// [bin * nblocks + block] for the exclusive scan. A radix sort needed two passes of count + scatter for the 626 ids
// of 8x8 tiles at 200x200, each scatter writing keys and values (docs/perf.md).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 8) in;
layout(binding = COUNT_TILES_KEYS) uniform usamplerBuffer keys;  // texel fetches (llvmpipe: docs/architecture.md)
layout(std430, binding = COUNT_TILES_BLOCK_HIST) writeonly buffer Hist { uint block_hist[]; };  // [bin * nblocks + block]
layout(push_constant) uniform Push { TileKeyArgs args; };

void main() {
  uint block = gl_GlobalInvocationID.x;
  if (block >= args.blocks) return;
  uint hist[COUNTING_SORT_BINS];
  for (uint d = 0u; d < COUNTING_SORT_BINS; ++d) hist[d] = 0u;
  uint first = block * COUNTING_SORT_BLOCK, last = min(args.keys, first + COUNTING_SORT_BLOCK);
  for (uint i = first; i < last; ++i) hist[min(texelFetch(keys, int(i)).x >> ENTRY_TILE_SHIFT, args.bins - 1u)]++;
  for (uint d = 0u; d < args.bins; ++d) block_hist[d * args.blocks + block] = hist[d];
}
