#version 450
// FmaPeak: the device's multiply-add throughput. Each invocation runs 8 independent chains of a = a * b + c for
// args.n iterations (2 FLOP each); the result is stored so the compiler keeps the work.
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(std430, binding = 0) writeonly buffer Out { float result[]; };
layout(push_constant) uniform Push { KernelArgs args; };

void main() {
  float s = float(gl_GlobalInvocationID.x) * 1e-7;
  float a0 = s, a1 = s + 0.1, a2 = s + 0.2, a3 = s + 0.3, a4 = s + 0.4, a5 = s + 0.5, a6 = s + 0.6, a7 = s + 0.7;
  const float b = 0.999, c = 0.001;
  for (uint i = 0u; i < args.n; ++i) {
    a0 = a0 * b + c; a1 = a1 * b + c; a2 = a2 * b + c; a3 = a3 * b + c;
    a4 = a4 * b + c; a5 = a5 * b + c; a6 = a6 * b + c; a7 = a7 * b + c;
  }
  result[gl_GlobalInvocationID.x] = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;
}
