// Mip-splatting's 3D filter (engine/train/filter3d.h): its sizes from the training cameras, the filtered
// parameters, and their gradients against central differences.
#include <catch2/catch.hpp>

#include <cmath>

#include "engine/train/filter3d.h"

using namespace splatrel;

namespace {
GaussianModel gaussians() {
  GaussianModel m;
  m.resize(4);
  const float means[4][3] = {{0, 0, 2}, {0.3f, -0.2f, 5}, {0, 0, -3}, {40, 0, 2}};  // the last two: behind, outside
  for (size_t i = 0; i < 4; ++i) {
    for (int k = 0; k < 3; ++k) {
      m.group(ParamGroup::Means)[3 * i + k] = means[i][k];
      m.group(ParamGroup::LogScales)[3 * i + k] = -5.0f + 1.5f * float(k) + 0.5f * float(i);
    }
    m.group(ParamGroup::Quats)[4 * i] = 1.0f;
    m.group(ParamGroup::OpacityLogits)[i] = -2.0f + 1.7f * float(i);
  }
  return m;
}
}  // namespace

TEST_CASE("3D filter: size from the nearest camera that sees a Gaussian, the largest for the unseen", "[filter3d]") {
  View v;
  v.camera.width = 64;
  v.camera.height = 48;
  v.camera.fx = v.camera.fy = 100;
  v.camera.cx = 32;
  v.camera.cy = 24;  // identity pose: looks along +z
  View far = v;
  far.camera.viewmat[3][2] = 3.0f;  // the same direction, 3 units farther back
  far.camera.fx = far.camera.fy = 50;
  const GaussianModel m = gaussians();
  const auto f = filter3d::sizes(m, {far, v});
  REQUIRE(f.size() == 4);
  CHECK(f[0] == Approx(std::sqrt(0.2) * 2 / 100));  // nearest depth over the largest focal length
  CHECK(f[1] == Approx(std::sqrt(0.2) * 5 / 100));
  CHECK(f[2] == Approx(std::sqrt(0.2) * 5 / 100));  // seen by no camera: the largest size found
  CHECK(f[3] == Approx(std::sqrt(0.2) * 5 / 100));
}

TEST_CASE("3D filter: filtered scales and opacity, and their gradients against finite differences", "[filter3d][gradients]") {
  const GaussianModel m = gaussians();
  const std::vector<float> f{0.01f, 0.02f, 0.0f, 0.005f};
  std::vector<float> ls, lo;
  filter3d::apply(m, f, ls, lo);
  for (size_t i = 0; i < 4; ++i) {
    const double f2 = double(f[i]) * f[i];
    double P = 1;
    for (int k = 0; k < 3; ++k) {
      const double s2 = std::exp(2.0 * m.group(ParamGroup::LogScales)[3 * i + k]);
      CHECK(std::exp(2.0 * ls[3 * i + k]) == Approx(s2 + f2).epsilon(1e-5));
      P *= std::sqrt(s2 / (s2 + f2));
    }
    const double o = 1 / (1 + std::exp(-double(m.group(ParamGroup::OpacityLogits)[i])));
    CHECK(1 / (1 + std::exp(-double(lo[i]))) == Approx(o * P).epsilon(1e-5));
  }
  CHECK(lo[2] == m.group(ParamGroup::OpacityLogits)[2]);  // no filter: unchanged
  // L = sum(ws . filtered log-scales) + sum(wo . filtered logits)
  const double ws[3] = {0.7, -1.3, 0.4}, wo = -0.9;
  auto loss = [&](const GaussianModel& x) {
    std::vector<float> a, b;
    filter3d::apply(x, f, a, b);
    double s = 0;
    for (size_t i = 0; i < 4; ++i) {
      for (int k = 0; k < 3; ++k) s += ws[k] * a[3 * i + k];
      s += wo * b[i];
    }
    return s;
  };
  GaussianModel g = m;
  for (size_t i = 0; i < 4; ++i) {
    for (int k = 0; k < 3; ++k) g.group(ParamGroup::LogScales)[3 * i + k] = float(ws[k]);
    g.group(ParamGroup::OpacityLogits)[i] = float(wo);
  }
  filter3d::backward(m, f, lo, g);
  const float h = 1e-2f;
  for (size_t i = 0; i < 4; ++i) {
    for (auto [group, j] :
         {std::pair{ParamGroup::OpacityLogits, i}, std::pair{ParamGroup::LogScales, 3 * i}, std::pair{ParamGroup::LogScales, 3 * i + 2}}) {
      GaussianModel a = m, b = m;
      a.group(group)[j] += h;
      b.group(group)[j] -= h;
      INFO(paramGroupName(group) << " " << j);
      CHECK(g.group(group)[j] == Approx((loss(a) - loss(b)) / (2 * h)).epsilon(2e-3).margin(2e-4));
    }
  }
  const GaussianModel baked = filter3d::baked(m, f);
  CHECK(baked.group(ParamGroup::LogScales) == ls);
  CHECK(baked.group(ParamGroup::OpacityLogits) == lo);
  CHECK(baked.group(ParamGroup::Means) == m.group(ParamGroup::Means));
}
