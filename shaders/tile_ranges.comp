#version 450
// TileRanges (after the radix sort of the tile keys): [begin, end) of each tile in the sorted list (ranges start
// zeroed), and each sorted position's Gaussian, which the rasterize kernels read directly.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(binding = TILE_RANGES_KEYS) uniform usamplerBuffer tile_keys;  // texel fetches (llvmpipe: docs/architecture.md)
layout(binding = TILE_RANGES_ORDER) uniform usamplerBuffer order;      // sorted position -> entry index
layout(binding = TILE_RANGES_ISECT_GAUSS) uniform usamplerBuffer isect_gauss;  // entry index -> Gaussian
layout(std430, binding = TILE_RANGES_RANGES) buffer Ranges { uvec2 ranges[]; };
layout(std430, binding = TILE_RANGES_GAUSS) writeonly buffer ListGauss { uint list_gauss[]; };
layout(push_constant) uniform Push { TileRangeArgs args; };

void main() {
  uint s = gl_GlobalInvocationID.x;
  uint m = args.intersections;
  if (s >= m) return;
  list_gauss[s] = texelFetch(isect_gauss, int(texelFetch(order, int(s)).x)).x;
  uint t = texelFetch(tile_keys, int(s)).x;
  uint prev = texelFetch(tile_keys, int(max(s, 1u) - 1u)).x, next = texelFetch(tile_keys, int(min(s + 1u, m - 1u))).x;
  if (s == 0u || prev != t) ranges[t].x = s;
  if (s == m - 1u || next != t) ranges[t].y = s + 1u;
}
