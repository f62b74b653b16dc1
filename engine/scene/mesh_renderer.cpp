#include "engine/scene/mesh_renderer.h"

#include "engine/scene/mesh_layout.h"

namespace splatrel {

MeshRenderer::MeshRenderer(VulkanContext& ctx, const SceneMesh& s)
    : ctx_(&ctx), triangles_(uint32_t(s.triangles.size())), camera_(ctx, "mesh.camera"), positions_(ctx, "mesh.positions"),
      normals_(ctx, "mesh.normals"), uvs_(ctx, "mesh.uvs"), tris_(ctx, "mesh.triangles"), materials_(ctx, "mesh.materials"),
      texels_(ctx, "mesh.texels"), depth_(ctx, "mesh.depth_bits"), ids_(ctx, "mesh.triangle_ids"), outRgba_(ctx, "mesh.rgba"),
      outDepth_(ctx, "mesh.depth"), outId_(ctx, "mesh.object_ids") {
  raster_ = std::make_unique<ComputeKernel>(ctx, "mesh_raster", 5, 0);
  resolve_ = std::make_unique<ComputeKernel>(ctx, "mesh_resolve", 12, 0);
  seq_ = std::make_unique<CommandSequence>(ctx);
  positions_.upload(s.positions.data(), s.positions.size() * 12);
  normals_.upload(s.normals.data(), s.normals.size() * 12);
  uvs_.upload(s.uvs.data(), s.uvs.size() * 8);
  std::vector<gpu::MeshTriangle> tris(s.triangles.size());
  for (size_t t = 0; t < tris.size(); ++t) {
    tris[t].vertices = glm::uvec4(s.triangles[t], s.triangleMaterial[t]);
    tris[t].object = glm::uvec4(s.triangleObject[t], 0, 0, 0);
  }
  tris_.upload(tris.data(), tris.size() * sizeof(gpu::MeshTriangle));
  std::vector<uint32_t> texels;
  std::vector<glm::uvec4> texInfo;
  for (const auto& t : s.textures) {
    texInfo.push_back(glm::uvec4(texels.size(), t.width, t.height, 1));
    texels.insert(texels.end(), t.rgba8.begin(), t.rgba8.end());
  }
  if (texels.empty()) texels.push_back(0xFFFFFFFFu);
  texels_.upload(texels.data(), texels.size() * 4);
  std::vector<gpu::MeshMaterial> mats;
  for (const auto& m : s.materials) {
    gpu::MeshMaterial g{};
    g.baseColor = m.baseColor;
    g.texture = m.texture >= 0 ? texInfo[m.texture] : glm::uvec4(0);
    mats.push_back(g);
  }
  materials_.upload(mats.data(), mats.size() * sizeof(gpu::MeshMaterial));
}

MeshView MeshRenderer::render(const Camera& cam, const glm::vec3& light, float ambient) {
  const size_t P = size_t(cam.width) * cam.height;
  depth_.reserve(P * 4);
  ids_.reserve(P * 4);
  outRgba_.reserve(P * 16);
  outDepth_.reserve(P * 4);
  outId_.reserve(P * 4);
  gpu::MeshCamera mc{};
  mc.viewmat = cam.viewmat;
  mc.intrinsics = glm::vec4(cam.fx, cam.fy, cam.cx, cam.cy);
  mc.light = glm::vec4(glm::normalize(light), ambient);
  mc.dims = glm::uvec4(cam.width, cam.height, triangles_, 0);
  camera_.upload(&mc, sizeof(mc));
  const uint32_t groups = (triangles_ + 63) / 64;
  seq_->begin();
  seq_->fill(depth_, 0xFFFFFFFFu, P * 4);
  seq_->fill(ids_, 0xFFFFFFFFu, P * 4);
  seq_->dispatch(*raster_, {&camera_, &positions_, &tris_, &depth_, &ids_}, nullptr, groups);
  seq_->submit();
  mc.dims.w = 1;  // second pass: triangle ids at the winning depth
  camera_.upload(&mc, sizeof(mc));
  seq_->begin();
  seq_->dispatch(*raster_, {&camera_, &positions_, &tris_, &depth_, &ids_}, nullptr, groups);
  seq_->dispatch(*resolve_,
                 {&camera_, &positions_, &tris_, &depth_, &ids_, &normals_, &uvs_, &materials_, &texels_, &outRgba_, &outDepth_, &outId_},
                 nullptr, (cam.width + 15) / 16, (cam.height + 15) / 16);
  seq_->submit();
  MeshView v;
  v.width = cam.width;
  v.height = cam.height;
  v.rgba = outRgba_.downloadVector<float>(P * 4);
  v.depth = outDepth_.downloadVector<float>(P);
  v.objects = outId_.downloadVector<uint32_t>(P);
  return v;
}

}  // namespace splatrel
