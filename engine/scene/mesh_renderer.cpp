#include "engine/scene/mesh_renderer.h"

#include "engine/scene/mesh_layout.h"

#include <algorithm>
#include <cmath>

namespace splatrel {

std::vector<glm::uvec2> meshTilePairs(const std::vector<glm::vec3>& positions, const std::vector<glm::uvec3>& triangles,
                                      const Camera& cam) {
  const int W = cam.width, H = cam.height, tilesX = (W + MESH_TILE - 1) / MESH_TILE;
  const float nearZ = float(MESH_NEAR_PLANE);
  std::vector<glm::uvec2> pairs;
  for (uint32_t t = 0; t < triangles.size(); ++t) {
    glm::vec3 v[3];
    for (int i = 0; i < 3; ++i) v[i] = glm::vec3(cam.viewmat * glm::vec4(positions[triangles[t][i]], 1.0f));
    // The shader's near-plane clip (Sutherland-Hodgman, one plane), for the box only.
    glm::vec2 lo(1e30f), hi(-1e30f);
    int n = 0;
    for (int i = 0; i < 3; ++i) {
      const glm::vec3 p = v[i], q = v[(i + 1) % 3];
      const bool pin = p.z >= nearZ, qin = q.z >= nearZ;
      glm::vec3 out[2];
      int m = 0;
      if (pin) out[m++] = p;
      if (pin != qin) out[m++] = p + (q - p) * ((nearZ - p.z) / (q.z - p.z));
      for (int j = 0; j < m; ++j) {
        const glm::vec2 s(cam.fx * out[j].x / out[j].z + cam.cx, cam.fy * out[j].y / out[j].z + cam.cy);
        lo = glm::min(lo, s), hi = glm::max(hi, s), ++n;
      }
    }
    if (n < 3 || !(lo.x <= hi.x && lo.y <= hi.y)) continue;
    // Clamped in float before the integer conversion (a vertex clipped at the near plane can project far out).
    lo = glm::clamp(lo, glm::vec2(-2.0f), glm::vec2(float(W) + 2.0f, float(H) + 2.0f));
    hi = glm::clamp(hi, glm::vec2(-2.0f), glm::vec2(float(W) + 2.0f, float(H) + 2.0f));
    // Pixel centers x + 0.5 inside [lo, hi], grown by a pixel against rounding.
    const int x0 = std::max(0, int(std::floor(lo.x)) - 1), x1 = std::min(W - 1, int(std::ceil(hi.x)) + 1);
    const int y0 = std::max(0, int(std::floor(lo.y)) - 1), y1 = std::min(H - 1, int(std::ceil(hi.y)) + 1);
    if (x0 > x1 || y0 > y1) continue;
    for (int ty = y0 / MESH_TILE; ty <= y1 / MESH_TILE; ++ty)
      for (int tx = x0 / MESH_TILE; tx <= x1 / MESH_TILE; ++tx) pairs.push_back(glm::uvec2(t, uint32_t(ty * tilesX + tx)));
  }
  return pairs;
}

MeshRenderer::MeshRenderer(VulkanContext& ctx, const SceneMesh& s)
    : ctx_(&ctx),
      positionsHost_(s.positions),
      trianglesHost_(s.triangles),
      camera_(ctx, "mesh.camera"),
      pairs_(ctx, "mesh.tile_pairs"),
      positions_(ctx, "mesh.positions"),
      normals_(ctx, "mesh.normals"),
      uvs_(ctx, "mesh.uvs"),
      colors_(ctx, "mesh.colors"),
      tris_(ctx, "mesh.triangles"),
      materials_(ctx, "mesh.materials"),
      texels_(ctx, "mesh.texels"),
      depth_(ctx, "mesh.depth_bits"),
      ids_(ctx, "mesh.triangle_ids"),
      outRgba_(ctx, "mesh.rgba"),
      outDepth_(ctx, "mesh.depth"),
      outId_(ctx, "mesh.object_ids") {
  raster_ = std::make_unique<ComputeKernel>(ctx, KernelLayout("mesh_raster", MESH_RASTER_BINDINGS, 0));
  resolve_ = std::make_unique<ComputeKernel>(ctx, KernelLayout("mesh_resolve", MESH_RESOLVE_BINDINGS, 0));
  seq_ = std::make_unique<CommandSequence>(ctx);
  positions_.upload(s.positions.data(), s.positions.size() * 12);
  normals_.upload(s.normals.data(), s.normals.size() * 12);
  uvs_.upload(s.uvs.data(), s.uvs.size() * 8);
  if (s.colors.size() == s.positions.size()) colors_.upload(s.colors.data(), s.colors.size() * 12);
  else {
    const std::vector<glm::vec3> white(std::max<size_t>(s.positions.size(), 1), glm::vec3(1.0f));
    colors_.upload(white.data(), white.size() * 12);
  }
  std::vector<gpu::MeshTriangle> tris(s.triangles.size());
  for (size_t t = 0; t < tris.size(); ++t) {
    tris[t].vertices = glm::uvec4(s.triangles[t], s.triangleMaterial[t]);
    tris[t].object = glm::uvec4(s.triangleObject[t], s.colors.size() == s.positions.size() ? 1u : 0u, 0, 0);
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
  const std::vector<glm::uvec2> pairs = meshTilePairs(positionsHost_, trianglesHost_, cam);
  mc.dims = glm::uvec4(cam.width, cam.height, uint32_t(pairs.size()), 0);
  camera_.upload(&mc, sizeof(mc));
  const glm::uvec2 none(0);
  pairs_.upload(pairs.empty() ? &none : pairs.data(), std::max<size_t>(1, pairs.size()) * sizeof(glm::uvec2));
  // Groups of 64 in a 2D grid: at most 65535 along x (the dispatch limit every device meets).
  const uint32_t groups = uint32_t((pairs.size() + 63) / 64), gx = std::max(1u, std::min(groups, 65535u)),
                 gy = std::max(1u, (groups + gx - 1) / gx);
  seq_->begin();
  seq_->fill(depth_, 0xFFFFFFFFu, P * 4);
  seq_->fill(ids_, 0xFFFFFFFFu, P * 4);
  auto rasterBindings = [&] {
    return Bindings(*raster_, {{MESH_RASTER_CAMERA, &camera_},
                               {MESH_RASTER_POSITIONS, &positions_},
                               {MESH_RASTER_TRIANGLES, &tris_},
                               {MESH_RASTER_DEPTH, &depth_},
                               {MESH_RASTER_TRIANGLE_IDS, &ids_},
                               {MESH_RASTER_PAIRS, &pairs_}});
  };
  seq_->dispatch(rasterBindings(), gx, gy);
  seq_->submit();
  mc.dims.w = 1;  // second pass: triangle ids at the winning depth
  camera_.upload(&mc, sizeof(mc));
  seq_->begin();
  seq_->dispatch(rasterBindings(), gx, gy);
  seq_->dispatch(Bindings(*resolve_, {{MESH_RESOLVE_CAMERA, &camera_},
                                      {MESH_RESOLVE_POSITIONS, &positions_},
                                      {MESH_RESOLVE_TRIANGLES, &tris_},
                                      {MESH_RESOLVE_DEPTH, &depth_},
                                      {MESH_RESOLVE_TRIANGLE_IDS, &ids_},
                                      {MESH_RESOLVE_NORMALS, &normals_},
                                      {MESH_RESOLVE_UVS, &uvs_},
                                      {MESH_RESOLVE_MATERIALS, &materials_},
                                      {MESH_RESOLVE_TEXELS, &texels_},
                                      {MESH_RESOLVE_OUT_RGBA, &outRgba_},
                                      {MESH_RESOLVE_OUT_DEPTH, &outDepth_},
                                      {MESH_RESOLVE_OUT_ID, &outId_},
                                      {MESH_RESOLVE_COLORS, &colors_}}),
                 (cam.width + 15) / 16, (cam.height + 15) / 16);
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
