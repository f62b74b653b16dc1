#pragma once
// A glTF scene flattened to world-space triangles with per-triangle object ids, materials, textures and cameras.
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <string>
#include <vector>

namespace splatrel {

// An object of a scene: a glTF node (see docs/formats.md for the naming and `extras` convention).
struct SceneObject {
  int id = 0;             // instance id, 1-based (0 = background in instance maps)
  std::string name;       // node name
  std::string className;  // extras.class, else the name without trailing digits/underscores
  int node = -1;          // glTF node index
  int parent = 0;         // id of the enclosing object (its node is an ancestor), 0 = none
  int mesh = -1;          // glTF mesh index of the node (same mesh = "same as"), -1 = several / none
  glm::vec3 bboxMin{1e30f}, bboxMax{-1e30f};
  nlohmann::json extras;  // the node's extras, verbatim
};

// The sRGB transfer function (IEC 61966-2-1) both ways, per channel in [0, 1]: glTF base color factors are linear,
// its color textures sRGB-encoded, and images are written sRGB-encoded.
inline float srgbToLinear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }
inline float linearToSrgb(float c) {
  c = c < 0.0f ? 0.0f : c > 1.0f ? 1.0f : c;
  return c <= 0.0031308f ? c * 12.92f : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

// Base color of a material: a linear factor times an optional sRGB-encoded RGBA8 texture.
struct SceneMaterial {
  glm::vec4 baseColor{1.0f};
  int texture = -1;  // index into SceneMesh::textures
};

// Texels of all a scene's textures together: the loader halves the largest textures past it (64 MiB of RGBA8).
constexpr size_t kSceneMaxTexels = size_t(16) << 20;

struct SceneTexture {
  int width = 0, height = 0;
  std::vector<uint32_t> rgba8;  // packed R | G << 8 | B << 16 | A << 24
};

// A perspective camera of the glTF file (node world transform; glTF cameras look down -Z with +Y up).
struct SceneCamera {
  std::string name;
  glm::mat4 cameraToWorld{1.0f};
  float yfov = 0.8f;         // vertical field of view, radians
  float aspectRatio = 0.0f;  // width / height when the file gives one, else 0
};

// A scene flattened to world-space indexed triangles, with per-triangle material and object.
struct SceneMesh {
  std::vector<glm::vec3> positions, normals;
  std::vector<glm::vec2> uvs;
  std::vector<glm::vec3> colors;  // per vertex: COLOR_0 (linear RGB; 1 where a primitive has none); empty when no
                                  // primitive has COLOR_0 (then nothing is multiplied: renders stay bit for bit)
  std::vector<glm::uvec3> triangles;
  std::vector<uint32_t> triangleMaterial, triangleObject;  // object id per triangle
  std::vector<SceneMaterial> materials;
  std::vector<SceneTexture> textures;
  std::vector<SceneObject> objects;  // objects[i].id == i + 1
  std::vector<SceneCamera> cameras;  // perspective cameras of the file, in node order
  std::vector<std::string> warnings;
  size_t nodeCount = 0;
  glm::vec3 boundsMin{1e30f}, boundsMax{-1e30f};
};

// A point on the scene's surface with its color, normal and object id.
struct SurfacePoint {
  glm::vec3 position, color, normal{0, 0, 1};
  uint32_t object = 0;
};

// Loads a .gltf or .glb file; unsupported extensions and features add one warning each (never an error).
SceneMesh loadGltfScene(const std::string& path);

// Halves the largest of the scene's textures (2x2 box filter) until all hold at most `budget` texels, with one
// warning; the loader calls it with kSceneMaxTexels.
void limitSceneTexels(SceneMesh& scene, size_t budget = kSceneMaxTexels);

}  // namespace splatrel
