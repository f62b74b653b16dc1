#version 450
// EmitIntersections: one invocation per Gaussian in depth order. Writes each (tile, Gaussian) pair at its fixed
// index offsets[i] + k, so the later stable sort by tile keeps depth order and every pair keeps its slot index.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 128) in;
layout(std430, binding = 0) readonly buffer CameraBuf { RasterCamera cam; };
layout(std430, binding = 1) readonly buffer SortedIds { uint sorted_ids[]; };
layout(std430, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 3) readonly buffer RectBuf { uvec4 rects[]; };
layout(std430, binding = 4) writeonly buffer IsectTile { uint isect_tile[]; };
layout(std430, binding = 5) writeonly buffer IsectIndex { uint isect_index[]; };
layout(std430, binding = 6) writeonly buffer IsectGauss { uint isect_gauss[]; };

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= cam.counts.x) return;
  uint g = sorted_ids[i];
  uint o = offsets[i];
  if (offsets[i + 1u] == o) return;
  uvec4 r = rects[g];
  uint tw = cam.dims.z;
  for (uint y = r.y; y < r.w; ++y)
    for (uint x = r.x; x < r.z; ++x) {
      isect_tile[o] = y * tw + x;
      isect_index[o] = o;
      isect_gauss[o] = g;
      ++o;
    }
}
