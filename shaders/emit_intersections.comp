#version 450
// EmitIntersections: one invocation per Gaussian in depth order. Writes each (tile, Gaussian) pair at its fixed
// index offsets[i] + k, so the later stable sort by tile keeps depth order and every pair keeps its slot index.
// The tiles are those ProjectFwd counted (the same rowTiles runs), so each range is filled exactly; as a guard
// against the two kernels rounding differently, a run never writes past its range and a short one is padded with
// the tile id one past the grid (sorted last, outside every tile's range; their gradient slots stay zero).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"
#include "tile_cull.glsl"

layout(local_size_x = 128) in;
// PACKED (the counting sort's keys): one word per entry, tile id << ENTRY_TILE_SHIFT | Gaussian, in isect_tile (a
// store per entry is most of this kernel's time on CPU drivers); else tile ids and Gaussians in two arrays.
layout(constant_id = 0) const bool PACKED = false;
// The camera as push constants (RasterCamera in raster_layout.h says why).
layout(push_constant) uniform CameraPush { RasterCamera cam; };
layout(binding = EMIT_SORTED_IDS) uniform usamplerBuffer sorted_ids;  // inputs as texel buffers (llvmpipe: docs/architecture.md)
layout(binding = EMIT_OFFSETS) uniform usamplerBuffer offsets;
layout(std430, binding = EMIT_ISECT_TILE) writeonly buffer IsectTile { uint isect_tile[]; };
layout(std430, binding = EMIT_ISECT_GAUSS) writeonly buffer IsectGauss { uint isect_gauss[]; };
layout(binding = EMIT_SPLATS) uniform samplerBuffer splat_texels;  // Splat2D as 3 vec4 per Gaussian

// Entry o: tile id `tile` of Gaussian g.
void putEntry(uint o, uint tile, uint g) {
  if (PACKED) {
    isect_tile[o] = tile << ENTRY_TILE_SHIFT | g;
  } else {
    isect_tile[o] = tile;
    isect_gauss[o] = g;
  }
}

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= cam.counts.x) return;
  uint g = texelFetch(sorted_ids, int(i)).x;
  uint o = texelFetch(offsets, int(i)).x;
  uint end = texelFetch(offsets, int(i + 1u)).x;
  if (end == o) return;
  uint tw = cam.dims.z;
  Splat2D s;
  s.xy_depth_opacity = texelFetch(splat_texels, int(3u * g));
  s.conic_radius = texelFetch(splat_texels, int(3u * g + 1u));
  s.rgb = texelFetch(splat_texels, int(3u * g + 2u));
  // The tile rectangle again from the splat's center and support box, as ProjectFwd computed it (the same floats):
  // cheaper than fetching ProjectFwd's, a fifth random fetch per Gaussian in depth order (docs/perf.md).
  uvec4 r = tileRect(s.xy_depth_opacity.xy, vec2(s.conic_radius.w, s.rgb.w), cam.counts.w, cam.dims.x, cam.dims.y);
  const RowCull cull = rowCullOf(s, alphaLevel(s.xy_depth_opacity.w));
  for (uint y = r.y; y < r.w; ++y) {
    uvec2 run = rowTiles(cull, r, y, cam.counts.w, cam.dims.xy);
    for (uint x = run.x; x < run.y && o < end; ++x) putEntry(o++, y * tw + x, g);
  }
  for (; o < end; ++o) putEntry(o, tw * cam.dims.w, g);
}
