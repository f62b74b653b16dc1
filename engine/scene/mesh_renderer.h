#pragma once
// A triangle rasterizer on Vulkan compute for authored scenes: color, depth and object-id images of a glTF mesh.
#include <memory>
#include <vector>

#include "engine/raster/camera.h"
#include "engine/scene/scene_mesh.h"
#include "engine/vulkan/command_sequence.h"
#include "engine/vulkan/compute_kernel.h"
#include "engine/vulkan/gpu_buffer.h"

namespace splatrel {

// One rendered view of a mesh scene.
struct MeshView {
  int width = 0, height = 0;
  std::vector<float> rgba;        // 4 per pixel; alpha 0 on the background
  std::vector<float> depth;       // camera z, 0 on the background
  std::vector<uint32_t> objects;  // object id per pixel, 0 on the background
};

// The (triangle, tile) pairs MeshRaster rasterizes for one view: each triangle's near-clipped screen box, grown by
// a pixel, in tiles of MESH_TILE pixels (tile index ty * tilesX + tx), triangles in order. Exposed for tests.
std::vector<glm::uvec2> meshTilePairs(const std::vector<glm::vec3>& positions, const std::vector<glm::uvec3>& triangles, const Camera& cam);

// Renders a SceneMesh on the device with compute shaders (MeshRaster twice, then MeshResolve).
class MeshRenderer {
 public:
  MeshRenderer(VulkanContext& ctx, const SceneMesh& scene);
  // Renders one view; light is a world direction towards the light.
  MeshView render(const Camera& cam, const glm::vec3& light = glm::vec3(0.3f, 1.0f, 0.5f), float ambient = 0.35f);

 private:
  VulkanContext* ctx_;
  std::vector<glm::vec3> positionsHost_;
  std::vector<glm::uvec3> trianglesHost_;
  std::unique_ptr<ComputeKernel> raster_, resolve_;
  std::unique_ptr<CommandSequence> seq_;
  GpuBuffer camera_, pairs_, positions_, normals_, uvs_, colors_, tris_, materials_, texels_, depth_, ids_, outRgba_, outDepth_, outId_;
};

}  // namespace splatrel
