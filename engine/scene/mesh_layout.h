// Layouts shared by the C++ mesh renderer and its GLSL kernels (std430).
#ifndef SPLATREL_MESH_LAYOUT_H
#define SPLATREL_MESH_LAYOUT_H
#ifdef __cplusplus
#include <cstdint>
#include <glm/glm.hpp>
namespace splatrel::gpu {
using mat4 = glm::mat4;
using vec4 = glm::vec4;
using uvec4 = glm::uvec4;
using uint = uint32_t;
#endif

// Screen tiles of the mesh rasterizer: an invocation rasterizes one triangle inside one tile.
#define MESH_TILE 32
// Triangles are clipped at camera z = MESH_NEAR_PLANE.
#define MESH_NEAR_PLANE 0.01

// One view of the mesh renderer.
struct MeshCamera {
  mat4 viewmat;     // world -> camera (OpenCV convention)
  vec4 intrinsics;  // fx, fy, cx, cy
  vec4 light;       // world direction towards the light (xyz), ambient (w)
  uvec4 dims;       // width, height, (triangle, tile) pairs (MeshRaster) or triangles, pass (0 = depth, 1 = id)
};

struct MeshTriangle {
  uvec4 vertices;  // three vertex indices, material index
  uvec4 object;    // object id, has vertex colors (1: multiply by COLOR_0), unused x2
};

struct MeshMaterial {
  vec4 baseColor;
  uvec4 texture;  // texel offset, width, height, has texture
};

// Named bindings of mesh_raster.comp and mesh_resolve.comp (their counts: *_BINDINGS).
#define MESH_RASTER_CAMERA 0
#define MESH_RASTER_POSITIONS 1
#define MESH_RASTER_TRIANGLES 2
#define MESH_RASTER_DEPTH 3
#define MESH_RASTER_TRIANGLE_IDS 4
#define MESH_RASTER_PAIRS 5
#define MESH_RASTER_BINDINGS 6
#define MESH_RESOLVE_CAMERA 0
#define MESH_RESOLVE_POSITIONS 1
#define MESH_RESOLVE_TRIANGLES 2
#define MESH_RESOLVE_DEPTH 3
#define MESH_RESOLVE_TRIANGLE_IDS 4
#define MESH_RESOLVE_NORMALS 5
#define MESH_RESOLVE_UVS 6
#define MESH_RESOLVE_MATERIALS 7
#define MESH_RESOLVE_TEXELS 8
#define MESH_RESOLVE_OUT_RGBA 9
#define MESH_RESOLVE_OUT_DEPTH 10
#define MESH_RESOLVE_OUT_ID 11
#define MESH_RESOLVE_COLORS 12
#define MESH_RESOLVE_BINDINGS 13

#ifdef __cplusplus
}  // namespace splatrel::gpu
#endif
#endif
