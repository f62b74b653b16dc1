#version 450
// ExpandCandidates: one invocation per mask word of CullCandidates. Each candidate's index goes to its rank (the
// exclusive scan of the masks' bit counts), in the Gaussians' order: `list` for ProjectFwd over the candidates (and
// densification's read of their screen-space gradients), `ids` the depth sort's values (which the sort moves).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 64) in;
layout(push_constant) uniform Push { ExpandArgs args; };
layout(binding = EXPAND_MASKS) uniform usamplerBuffer masks;
layout(binding = EXPAND_OFFSETS) uniform usamplerBuffer offsets;
layout(std430, binding = EXPAND_LIST) writeonly buffer List { uint list[]; };
layout(std430, binding = EXPAND_IDS) writeonly buffer Ids { uint ids[]; };

void main() {
  uint i = gl_GlobalInvocationID.x;
  if (i >= args.chunks) return;
  uint mask = texelFetch(masks, int(i)).x, o = texelFetch(offsets, int(i)).x;
  while (mask != 0u) {
    uint g = i * CULL_CHUNK + uint(findLSB(mask));
    mask &= mask - 1u;
    list[o] = g;
    ids[o] = g;
    ++o;
  }
}
