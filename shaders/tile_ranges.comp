#version 450
// TileRanges: [begin, end) of each tile in the tile-sorted intersection list (ranges start zeroed).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(std430, binding = 0) readonly buffer Keys { uint tile_keys[]; };
layout(std430, binding = 1) buffer Ranges { uvec2 ranges[]; };
layout(push_constant) uniform Push { KernelArgs args; };  // n = intersections

void main() {
  uint s = gl_GlobalInvocationID.x;
  uint m = args.n;
  if (s >= m) return;
  uint t = tile_keys[s];
  if (s == 0u || tile_keys[s - 1u] != t) ranges[t].x = s;
  if (s == m - 1u || tile_keys[s + 1u] != t) ranges[t].y = s + 1u;
}
