#version 450
// ScanExclusive: out[i] = sum of in[0..i), out[n] = total. One workgroup; each invocation scans a contiguous chunk.
// Optional gather (args.gather = 1): the input is in[idx[i]], so tile counts can be scanned in depth order.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(binding = SCAN_IN) uniform usamplerBuffer in_vals;  // texel fetches (llvmpipe: docs/architecture.md)
layout(binding = SCAN_GATHER) uniform usamplerBuffer gather_idx;
layout(std430, binding = SCAN_OUT) writeonly buffer Out { uint out_vals[]; };
layout(push_constant) uniform Push { ScanArgs args; };

shared uint s_sums[256];

uint load(uint i) { return texelFetch(in_vals, int(args.gather != 0u ? texelFetch(gather_idx, int(i)).x : i)).x; }

void main() {
  uint t = gl_LocalInvocationID.x;
  uint n = args.n;
  uint chunk = (n + 255u) / 256u;
  uint begin = min(n, t * chunk), end = min(n, begin + chunk);
  uint sum = 0u;
  for (uint i = begin; i < end; ++i) sum += load(i);
  s_sums[t] = sum;
  barrier();
  if (t == 0u) {
    uint acc = 0u;
    for (uint i = 0u; i < 256u; ++i) {
      uint v = s_sums[i];
      s_sums[i] = acc;
      acc += v;
    }
    out_vals[n] = acc;
  }
  barrier();
  uint acc = s_sums[t];
  for (uint i = begin; i < end; ++i) {
    uint v = load(i);
    out_vals[i] = acc;
    acc += v;
  }
}
