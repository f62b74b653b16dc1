#version 450
// MeshRaster: one invocation per (triangle, screen tile) pair the host binned (MESH_TILE x MESH_TILE pixels), so no
// invocation walks more than a tile's pixels: llvmpipe ends every loop of an invocation after 65535 iterations in
// all, and a near-clipped floor triangle's box is most of the frame (docs/loop_bounds.md). Pass 0 keeps the nearest
// depth per pixel (atomicMin on the float bits, positive depths order like their bits); pass 1 writes the smallest
// triangle index among those at that depth. Integer atomics only: the result does not depend on execution order.
#extension GL_GOOGLE_include_directive : require
#include "mesh_layout.h"
#include "mesh_common.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = MESH_RASTER_CAMERA) readonly buffer CamBuf { MeshCamera cam; };
layout(std430, binding = MESH_RASTER_POSITIONS) readonly buffer Pos { float positions[]; };
layout(std430, binding = MESH_RASTER_TRIANGLES) readonly buffer Tris { MeshTriangle tris[]; };
layout(std430, binding = MESH_RASTER_DEPTH) buffer Depth { uint depth_bits[]; };
layout(std430, binding = MESH_RASTER_TRIANGLE_IDS) buffer Ids { uint tri_ids[]; };
layout(std430, binding = MESH_RASTER_PAIRS) readonly buffer Pairs { uvec2 pairs[]; };  // (triangle, tile index)

vec3 camPoint(uint v) {
  vec3 p = vec3(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]);
  return (cam.viewmat * vec4(p, 1.0)).xyz;
}

void main() {
  const uint k = gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * gl_NumWorkGroups.x * gl_WorkGroupSize.x;
  if (k >= cam.dims.z) return;
  const uint t = pairs[k].x;
  uvec4 tv = tris[t].vertices;
  vec3 a = camPoint(tv.x), b = camPoint(tv.y), c = camPoint(tv.z);
  // Clip against the near plane (Sutherland-Hodgman, one plane): up to 4 vertices.
  vec3 inp[3] = vec3[3](a, b, c);
  vec3 poly[4];
  int n = 0;
  for (int i = 0; i < 3; ++i) {
    vec3 p = inp[i], q = inp[(i + 1) % 3];
    bool pin = p.z >= MESH_NEAR, qin = q.z >= MESH_NEAR;
    if (pin) poly[n++] = p;
    if (pin != qin && n < 4) poly[n++] = mix(p, q, (MESH_NEAR - p.z) / (q.z - p.z));
  }
  if (n < 3) return;
  vec2 s[4];
  for (int i = 0; i < n; ++i) s[i] = vec2(cam.intrinsics.x * poly[i].x / poly[i].z + cam.intrinsics.z,
                                         cam.intrinsics.y * poly[i].y / poly[i].z + cam.intrinsics.w);
  int W = int(cam.dims.x), H = int(cam.dims.y);
  const int tilesX = (W + MESH_TILE - 1) / MESH_TILE;
  const int tx = int(pairs[k].y) % tilesX, ty = int(pairs[k].y) / tilesX;
  for (int f = 1; f + 1 < n; ++f) {
    vec2 p0 = s[0], p1 = s[f], p2 = s[f + 1];
    float area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
    if (abs(area) < 1e-12) continue;
    vec2 lo = min(p0, min(p1, p2)), hi = max(p0, max(p1, p2));
    int x0 = max(tx * MESH_TILE, int(ceil(lo.x - 0.5))), x1 = min(min(W - 1, tx * MESH_TILE + MESH_TILE - 1), int(floor(hi.x - 0.5)));
    int y0 = max(ty * MESH_TILE, int(ceil(lo.y - 0.5))), y1 = min(min(H - 1, ty * MESH_TILE + MESH_TILE - 1), int(floor(hi.y - 0.5)));
    float sgn = area > 0.0 ? 1.0 : -1.0;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        vec2 pc = vec2(x, y) + 0.5;
        float e0 = sgn * ((p1.x - p0.x) * (pc.y - p0.y) - (p1.y - p0.y) * (pc.x - p0.x));
        float e1 = sgn * ((p2.x - p1.x) * (pc.y - p1.y) - (p2.y - p1.y) * (pc.x - p1.x));
        float e2 = sgn * ((p0.x - p2.x) * (pc.y - p2.y) - (p0.y - p2.y) * (pc.x - p2.x));
        if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) continue;
        float z = planeDepth(a, b, c, pixelRay(pc, cam.intrinsics));
        if (!(z >= MESH_NEAR)) continue;
        uint p = uint(y * W + x);
        uint bits = floatBitsToUint(z);
        if (cam.dims.w == 0u) atomicMin(depth_bits[p], bits);
        else if (depth_bits[p] == bits) atomicMin(tri_ids[p], t);
      }
  }
}
