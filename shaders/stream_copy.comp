#version 450
// StreamCopy: dst = src, one vec4 per invocation, each byte read or written once: the device's memory bandwidth
// for bench's roofline (docs/perf.md compares it with a native copy on the host and with a grid-stride loop).
#extension GL_GOOGLE_include_directive : require
#include "raster_layout.h"

layout(local_size_x = 256) in;
layout(std430, binding = STREAM_COPY_SRC) readonly buffer Src { vec4 src[]; };
layout(std430, binding = STREAM_COPY_DST) writeonly buffer Dst { vec4 dst[]; };
layout(push_constant) uniform Push { StreamArgs args; };

void main() {
  const uint i = gl_GlobalInvocationID.x;
  if (i < args.vec4s) dst[i] = src[i];
}
