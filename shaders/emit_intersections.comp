#version 450
// EmitIntersections: one invocation per Gaussian in depth order. Writes each (tile, Gaussian) pair at its fixed
// index offsets[i] + k, so the later stable sort by tile keeps depth order and every pair keeps its slot index.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "tile_cull.glsl"

layout(local_size_x = 128) in;
layout(std430, binding = 0) readonly buffer CameraBuf { RasterCamera cam; };
layout(std430, binding = 1) readonly buffer SortedIds { uint sorted_ids[]; };
layout(std430, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 3) readonly buffer RectBuf { uvec4 rects[]; };
layout(std430, binding = 4) writeonly buffer IsectTile { uint isect_tile[]; };
layout(std430, binding = 5) writeonly buffer IsectIndex { uint isect_index[]; };
layout(std430, binding = 6) writeonly buffer IsectGauss { uint isect_gauss[]; };
layout(std430, binding = 7) readonly buffer SplatBuf { Splat2D splats[]; };

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= cam.counts.x) return;
  uint g = sorted_ids[i];
  uint o = offsets[i];
  if (offsets[i + 1u] == o) return;
  uvec4 r = rects[g];
  uint tw = cam.dims.z;
  Splat2D s = splats[g];
  float opacity = s.xy_depth_opacity.w;
  float level = 2.0 * log(opacity / ALPHA_MIN);  // same expression as in ProjectFwd
  for (uint y = r.y; y < r.w; ++y)
    for (uint x = r.x; x < r.z; ++x) {
      if (!tileTouchesEllipse(s.xy_depth_opacity.xy, s.conic_radius.xyz, level, x, y)) continue;
      isect_tile[o] = y * tw + x;
      isect_index[o] = o;
      isect_gauss[o] = g;
      ++o;
    }
}
