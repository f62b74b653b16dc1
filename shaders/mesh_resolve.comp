#version 450
// MeshResolve: one invocation per pixel. From the winning triangle: perspective-correct barycentrics (ray against
// the triangle in camera space), base color x texture (bilinear, repeat) x vertex color, two-sided diffuse + ambient
// shading.
// Colors as glTF defines them: base color factors are linear, texels sRGB-encoded (decoded before filtering); the
// albedo is sRGB-encoded for the PNGs it becomes, and the headlight shading scales the encoded albedo (a shape cue,
// not a light model: scaled in linear light it flattened the shading; docs/architecture.md).
#extension GL_GOOGLE_include_directive : require
#include "mesh_layout.h"
#include "mesh_common.glsl"

layout(local_size_x = 16, local_size_y = 16) in;
layout(std430, binding = MESH_RESOLVE_CAMERA) readonly buffer CamBuf { MeshCamera cam; };
layout(std430, binding = MESH_RESOLVE_POSITIONS) readonly buffer Pos { float positions[]; };
layout(std430, binding = MESH_RESOLVE_TRIANGLES) readonly buffer Tris { MeshTriangle tris[]; };
layout(std430, binding = MESH_RESOLVE_DEPTH) readonly buffer Depth { uint depth_bits[]; };
layout(std430, binding = MESH_RESOLVE_TRIANGLE_IDS) readonly buffer Ids { uint tri_ids[]; };
layout(std430, binding = MESH_RESOLVE_NORMALS) readonly buffer Nor { float normals[]; };
layout(std430, binding = MESH_RESOLVE_UVS) readonly buffer Uv { float uvs[]; };
layout(std430, binding = MESH_RESOLVE_MATERIALS) readonly buffer Mats { MeshMaterial materials[]; };
layout(std430, binding = MESH_RESOLVE_TEXELS) readonly buffer Tex { uint texels[]; };
layout(std430, binding = MESH_RESOLVE_OUT_RGBA) writeonly buffer OutRgba { vec4 out_rgba[]; };
layout(std430, binding = MESH_RESOLVE_OUT_DEPTH) writeonly buffer OutDepth { float out_depth[]; };
layout(std430, binding = MESH_RESOLVE_OUT_ID) writeonly buffer OutId { uint out_id[]; };
layout(std430, binding = MESH_RESOLVE_COLORS) readonly buffer Col { float colors[]; };  // per vertex, linear RGB (COLOR_0)

vec3 worldPos(uint v) { return vec3(positions[3u * v], positions[3u * v + 1u], positions[3u * v + 2u]); }
vec3 worldNormal(uint v) { return vec3(normals[3u * v], normals[3u * v + 1u], normals[3u * v + 2u]); }
vec2 uvOf(uint v) { return vec2(uvs[2u * v], uvs[2u * v + 1u]); }
vec3 colorOf(uint v) { return vec3(colors[3u * v], colors[3u * v + 1u], colors[3u * v + 2u]); }

vec3 srgbToLinear(vec3 c) { return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c)); }
vec3 linearToSrgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

vec4 texel(uvec4 t, int x, int y) {
  x = ((x % int(t.y)) + int(t.y)) % int(t.y);
  y = ((y % int(t.z)) + int(t.z)) % int(t.z);
  uint v = texels[t.x + uint(y) * t.y + uint(x)];
  vec4 c = vec4(v & 255u, (v >> 8) & 255u, (v >> 16) & 255u, v >> 24) / 255.0;
  return vec4(srgbToLinear(c.rgb), c.a);
}

vec4 sampleTexture(uvec4 t, vec2 uv) {
  vec2 f = uv * vec2(t.yz) - 0.5;
  ivec2 i = ivec2(floor(f));
  vec2 w = f - vec2(i);
  return mix(mix(texel(t, i.x, i.y), texel(t, i.x + 1, i.y), w.x), mix(texel(t, i.x, i.y + 1), texel(t, i.x + 1, i.y + 1), w.x), w.y);
}

void main() {
  uvec2 px = gl_GlobalInvocationID.xy;
  uint W = cam.dims.x, H = cam.dims.y;
  if (px.x >= W || px.y >= H) return;
  uint p = px.y * W + px.x;
  uint t = tri_ids[p];
  if (t == 0xFFFFFFFFu) {
    out_rgba[p] = vec4(0.0);
    out_depth[p] = 0.0;
    out_id[p] = 0u;
    return;
  }
  uvec4 tv = tris[t].vertices;
  mat3 R = mat3(cam.viewmat);
  vec3 tr = cam.viewmat[3].xyz;
  vec3 a = R * worldPos(tv.x) + tr, b = R * worldPos(tv.y) + tr, c = R * worldPos(tv.z) + tr;
  vec3 r = pixelRay(vec2(px) + 0.5, cam.intrinsics);
  float z = uintBitsToFloat(depth_bits[p]);
  vec3 X = z * r;
  vec3 n = cross(b - a, c - a);
  float nn = dot(n, n);
  vec3 bary = vec3(dot(cross(c - b, X - b), n), dot(cross(a - c, X - c), n), dot(cross(b - a, X - a), n)) / nn;
  vec2 uv = bary.x * uvOf(tv.x) + bary.y * uvOf(tv.y) + bary.z * uvOf(tv.z);
  vec3 wn = normalize(bary.x * worldNormal(tv.x) + bary.y * worldNormal(tv.y) + bary.z * worldNormal(tv.z));
  MeshMaterial m = materials[tv.w];
  vec4 base = m.baseColor;
  if (m.texture.w != 0u) base *= sampleTexture(m.texture, uv);
  if (tris[t].object.y != 0u) base.rgb *= bary.x * colorOf(tv.x) + bary.y * colorOf(tv.y) + bary.z * colorOf(tv.z);
  float diffuse = abs(dot(wn, normalize(cam.light.xyz)));
  vec3 rgb = linearToSrgb(base.rgb) * (cam.light.w + (1.0 - cam.light.w) * diffuse);
  out_rgba[p] = vec4(rgb, 1.0);
  out_depth[p] = z;
  out_id[p] = tris[t].object.x;
}
