#version 450
// TileRangesFromOffsets: after the counting sort, tile t's entries are [offsets of bin t in block 0, those of bin
// t + 1 in block 0): the scan is bin-major, and its last element (bins * nblocks) is the total.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 64) in;
layout(binding = OFFSET_RANGES_BLOCK_OFFSETS) uniform usamplerBuffer block_offsets;
layout(std430, binding = OFFSET_RANGES_RANGES) writeonly buffer Ranges { uvec2 ranges[]; };
layout(push_constant) uniform Push { OffsetRangeArgs args; };

void main() {
  uint t = gl_GlobalInvocationID.x;
  if (t >= args.bins) return;
  ranges[t] = uvec2(texelFetch(block_offsets, int(t * args.blocks)).x, texelFetch(block_offsets, int((t + 1u) * args.blocks)).x);
}
