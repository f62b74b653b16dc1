#pragma once
// Random Gaussian scenes for rasterizer tests: seeded, with the hard cases (partly off-screen, near the near
// plane, very thin, very large) mixed in.
#include <cmath>
#include <random>

#include "engine/raster/camera.h"
#include "engine/raster/gaussian_model.h"
#include "engine/raster/splat_rasterizer.h"

namespace splatrel::test {

enum class SceneKind { Mixed, OffScreen, NearPlane, Thin, Large };

inline Camera testCamera(int w = 64, int h = 48) {
  Camera c;
  c.width = w;
  c.height = h;
  c.fx = 0.9f * w;
  c.fy = 0.9f * w;
  c.cx = 0.5f * w;
  c.cy = 0.5f * h;
  // A camera 0.3 to the side, slightly rotated, so the view matrix is not the identity.
  glm::mat4 R = glm::mat4(glm::mat3(glm::cos(0.1f), 0, -glm::sin(0.1f), 0, 1, 0, glm::sin(0.1f), 0, glm::cos(0.1f)));
  R[3] = glm::vec4(0.3f, -0.1f, 0.2f, 1.0f);
  c.viewmat = R;
  c.name = "test";
  return c;
}

inline GaussianModel randomScene(size_t n, uint32_t channels, uint32_t seed, SceneKind kind = SceneKind::Mixed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  auto U = [&](float a, float b) { return a + (b - a) * u(rng); };
  GaussianModel m;
  m.featureChannels = channels;
  m.resize(n);
  Camera cam = testCamera();
  glm::mat4 c2w = glm::inverse(cam.viewmat);
  for (size_t i = 0; i < n; ++i) {
    SceneKind k = kind;
    if (kind == SceneKind::Mixed) k = SceneKind(int(U(0, 5)) % 5);
    float z = U(1.0f, 6.0f), spread = 0.55f, ls = U(-3.2f, -1.2f);
    if (k == SceneKind::OffScreen) spread = 0.9f;
    if (k == SceneKind::NearPlane) z = U(0.15f, 0.6f);
    if (k == SceneKind::Large) ls = U(-0.2f, 0.6f);
    glm::vec3 pc(U(-spread, spread) * z, U(-spread, spread) * z * 0.75f, z);
    glm::vec3 pw = glm::vec3(c2w * glm::vec4(pc, 1.0f));
    for (int a = 0; a < 3; ++a) m.group(ParamGroup::Means)[3 * i + a] = pw[a];
    for (int a = 0; a < 3; ++a) m.group(ParamGroup::LogScales)[3 * i + a] = ls + U(-0.5f, 0.5f);
    if (k == SceneKind::Thin) m.group(ParamGroup::LogScales)[3 * i + int(U(0, 3)) % 3] = -7.0f;
    for (int a = 0; a < 4; ++a) m.group(ParamGroup::Quats)[4 * i + a] = U(-1, 1) + (a == 0 ? 1.5f : 0.0f);
    m.group(ParamGroup::OpacityLogits)[i] = U(-2.0f, 3.0f);
    for (int s = 0; s < GaussianModel::kShSlots * 3; ++s)
      m.group(ParamGroup::ShCoeffs)[i * GaussianModel::kShSlots * 3 + s] = s < 3 ? U(-1.2f, 1.2f) : U(-0.3f, 0.3f);
    for (uint32_t c = 0; c < channels; ++c) m.group(ParamGroup::Features)[i * channels + c] = U(-1, 1);
  }
  return m;
}

// Pixel gradients for P pixels and C channels, uniform in [-1, 1] (depth in [-depthScale, depthScale]), seeded.
inline PixelGrads randomPixelGrads(size_t P, uint32_t C, uint32_t seed, float depthScale = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  PixelGrads pg;
  pg.rgba.resize(P * 4);
  pg.depth.resize(P);
  pg.features.resize(P * C);
  for (auto& v : pg.rgba) v = u(rng);
  for (auto& v : pg.depth) v = depthScale * u(rng);
  for (auto& v : pg.features) v = u(rng);
  return pg;
}

}  // namespace splatrel::test
