#version 450
// CompactVisible: one invocation per Gaussian. The visible ones (tile count > 0 at 16x16) write their depth key
// and their index at their rank among the visible (an exclusive scan of the counts as flags), in the Gaussians'
// order: the depth sort then sorts only those (the same stable order of the visible as a sort of all), and
// ProjectBwd walks them in index order. A room's view sees ~10% of its Gaussians.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 128) in;
layout(push_constant) uniform Push { CompactArgs args; };
layout(binding = COMPACT_TILE_COUNTS) uniform usamplerBuffer tile_counts;  // texel fetches (llvmpipe: docs/architecture.md)
layout(binding = COMPACT_RANKS) uniform usamplerBuffer ranks;
layout(binding = COMPACT_DEPTH_KEYS) uniform usamplerBuffer depth_keys;
layout(std430, binding = COMPACT_KEYS_OUT) writeonly buffer KeysOut { uint keys_out[]; };
layout(std430, binding = COMPACT_IDS_OUT) writeonly buffer IdsOut { uint ids_out[]; };
layout(std430, binding = COMPACT_VISIBLE_IDS) writeonly buffer VisibleIds { uint visible_ids[]; };

void main() {
  uint g = gl_GlobalInvocationID.x;
  if (g >= args.n || texelFetch(tile_counts, int(g)).x == 0u) return;
  uint o = texelFetch(ranks, int(g)).x;
  keys_out[o] = texelFetch(depth_keys, int(g)).x;
  ids_out[o] = g;      // the sort's values (it moves them)
  visible_ids[o] = g;  // kept in index order
}
