#version 450
// ScanExclusive: out[i] = sum of in[0..i), out[n] = total. Each workgroup covers a contiguous part of the input
// (args.groups of them: one on its own, or several in three dispatches so that a CPU driver spreads the work over its
// threads, which run one workgroup each): mode SCAN_REDUCE writes each part's sum to partials[group], the partials
// are scanned by a one-group dispatch, and mode SCAN_DOWNSWEEP scans each part from its offset. Each invocation of a
// group scans a contiguous chunk of its part. args.source SCAN_GATHER_INPUT: the input is in[idx[i]], so tile
// counts can be scanned in depth order; SCAN_FLAGS: in[i] != 0 counts 1 (the ranks of the visible Gaussians);
// SCAN_BIT_COUNT: the set bits of in[i] (the ranks of CullCandidates' candidates).
// Integer sums: the same result for any split.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(binding = SCAN_IN) uniform usamplerBuffer in_vals;  // texel fetches (llvmpipe: docs/architecture.md)
layout(binding = SCAN_GATHER) uniform usamplerBuffer gather_idx;
layout(binding = SCAN_PART_OFFSETS) uniform usamplerBuffer part_offsets;  // SCAN_DOWNSWEEP: the scanned partials
layout(std430, binding = SCAN_OUT) writeonly buffer Out { uint out_vals[]; };
layout(std430, binding = SCAN_PARTIALS) writeonly buffer Partials { uint partials[]; };  // SCAN_REDUCE: each part's sum
layout(push_constant) uniform Push { ScanArgs args; };

shared uint s_sums[256];

uint load(uint i) {
  uint v = texelFetch(in_vals, int(args.source == SCAN_GATHER_INPUT ? texelFetch(gather_idx, int(i)).x : i)).x;
  return args.source == SCAN_FLAGS ? min(v, 1u) : args.source == SCAN_BIT_COUNT ? uint(bitCount(v)) : v;
}

void main() {
  uint t = gl_LocalInvocationID.x, part = gl_WorkGroupID.x;
  uint n = args.n;
  uint partSize = (n + args.groups - 1u) / args.groups;
  uint partBegin = min(n, part * partSize), partEnd = min(n, partBegin + partSize);
  uint chunk = (partEnd - partBegin + 255u) / 256u;
  uint begin = min(partEnd, partBegin + t * chunk), end = min(partEnd, begin + chunk);
  uint sum = 0u;
  for (uint i = begin; i < end; ++i) sum += load(i);
  s_sums[t] = sum;
  barrier();
  if (t == 0u) {
    uint acc = args.mode == SCAN_DOWNSWEEP ? texelFetch(part_offsets, int(part)).x : 0u;
    for (uint i = 0u; i < 256u; ++i) {
      uint v = s_sums[i];
      s_sums[i] = acc;
      acc += v;
    }
    if (args.mode == SCAN_REDUCE) partials[part] = acc;
    else if (part == args.groups - 1u) out_vals[n] = acc;
  }
  if (args.mode == SCAN_REDUCE) return;
  barrier();
  uint acc = s_sums[t];
  for (uint i = begin; i < end; ++i) {
    uint v = load(i);
    out_vals[i] = acc;
    acc += v;
  }
}
