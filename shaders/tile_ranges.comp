#version 450
// TileRanges: [begin, end) of each tile in the tile-sorted intersection list (ranges start zeroed).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(binding = TILE_RANGES_KEYS) uniform usamplerBuffer tile_keys;  // texel fetches (llvmpipe: docs/architecture.md)
layout(std430, binding = TILE_RANGES_RANGES) buffer Ranges { uvec2 ranges[]; };
layout(push_constant) uniform Push { TileRangeArgs args; };

void main() {
  uint s = gl_GlobalInvocationID.x;
  uint m = args.intersections;
  if (s >= m) return;
  uint t = texelFetch(tile_keys, int(s)).x;
  uint prev = texelFetch(tile_keys, int(max(s, 1u) - 1u)).x, next = texelFetch(tile_keys, int(min(s + 1u, m - 1u))).x;
  if (s == 0u || prev != t) ranges[t].x = s;
  if (s == m - 1u || next != t) ranges[t].y = s + 1u;
}
