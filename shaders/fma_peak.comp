#version 450
// FmaPeak: the device's multiply-add throughput. Each invocation runs 32 independent chains of a = fma(a, b, c)
// for args.iterations iterations (2 FLOP each): enough independent work per lane that neither latency nor the loop bounds
// it (docs/perf.md compares 8 chains). The result is stored so the compiler keeps the work.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(std430, binding = FMA_PEAK_OUT) writeonly buffer Out { float result[]; };
layout(push_constant) uniform Push { FmaArgs args; };

const uint CHAINS = 32u;

void main() {
  float s = float(gl_GlobalInvocationID.x) * 1e-7;
  float a[CHAINS];
  for (uint j = 0u; j < CHAINS; ++j) a[j] = s + 0.01 * float(j);
  const float b = 0.999, c = 0.001;
  for (uint i = 0u; i < args.iterations; ++i)
    for (uint j = 0u; j < CHAINS; ++j) a[j] = fma(a[j], b, c);
  float sum = 0.0;
  for (uint j = 0u; j < CHAINS; ++j) sum += a[j];
  result[gl_GlobalInvocationID.x] = sum;
}
