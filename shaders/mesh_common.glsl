// Camera-space geometry of the mesh renderer.
#ifndef SPLATREL_MESH_COMMON_GLSL
#define SPLATREL_MESH_COMMON_GLSL
const float MESH_NEAR = MESH_NEAR_PLANE;

vec3 pixelRay(vec2 pix, vec4 intr) { return vec3((pix.x - intr.z) / intr.x, (pix.y - intr.w) / intr.y, 1.0); }

// Depth (camera z) where the ray r (z = 1) meets the plane of triangle (a, b, c); <= 0 when it does not.
float planeDepth(vec3 a, vec3 b, vec3 c, vec3 r) {
  vec3 n = cross(b - a, c - a);
  float den = dot(n, r);
  if (abs(den) < 1e-20) return -1.0;
  return dot(n, a) / den;
}
#endif
