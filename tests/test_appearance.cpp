// Per-view appearance transforms (engine/optim/appearance.h): the gradients against central differences, Adam
// moving only the stepped view, the checkpoint state round trip and its refusals.
#include <catch2/catch.hpp>

#include <cstring>
#include <limits>
#include <algorithm>
#include <random>

#include "engine/optim/appearance.h"
#include "engine/raster/sh_basis.h"

#include <glm/glm.hpp>

using namespace splatrel;

TEST_CASE("appearance: gradients of the color transform and the identity pull match finite differences", "[appearance][gradients]") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const size_t P = 7 * 5;
  std::vector<float> rgb(P * 3), w(P * 3);
  for (auto& x : rgb) x = 0.5f + 0.5f * u(rng);
  for (auto& x : w) x = u(rng);
  ViewAppearance app(2, 0.01, 0.3);
  for (auto& q : app.params(1)) q += 0.2f * u(rng);
  // L = sum(w . out) + penalty: dL/d(out) = w.
  auto loss = [&](const ViewAppearance& a, const std::vector<float>& x) {
    double s = a.penalty(1);
    const auto out = a.apply(1, x);
    for (size_t i = 0; i < out.size(); ++i) s += double(w[i]) * out[i];
    return s;
  };
  std::vector<float> gp;
  const std::vector<float> gIn = app.backward(1, rgb, w, gp);
  REQUIRE(gp.size() == size_t(ViewAppearance::kParams));
  const float h = 1e-2f;  // the loss is linear in the inputs and quadratic in the parameters: central differences are exact up to rounding
  for (int k = 0; k < ViewAppearance::kParams; ++k) {
    ViewAppearance a = app, b = app;
    a.params(1)[size_t(k)] += h;
    b.params(1)[size_t(k)] -= h;
    INFO("parameter " << k);
    CHECK(gp[size_t(k)] == Approx((loss(a, rgb) - loss(b, rgb)) / (2 * h)).epsilon(1e-3).margin(1e-3));
  }
  for (size_t i = 0; i < rgb.size(); i += 5) {
    auto a = rgb, b = rgb;
    a[i] += h;
    b[i] -= h;
    INFO("input " << i);
    CHECK(gIn[i] == Approx((loss(app, a) - loss(app, b)) / (2 * h)).epsilon(1e-3).margin(1e-4));
  }
  // The identity transform passes the image through.
  CHECK(app.apply(0, rgb) == rgb);
  CHECK(app.penalty(0) == 0.0);
}

TEST_CASE("appearance: a step moves only its view, the state round-trips and damaged state is refused", "[appearance]") {
  ViewAppearance app(3, 0.05, 0.0);
  const std::vector<float> rgb(12, 0.5f), target(12, 0.7f);
  for (int s = 0; s < 50; ++s) {  // pull view 1's output up to the target: d/d(out) of 0.5 |out - target|^2
    const auto out = app.apply(1, rgb);
    std::vector<float> g(out.size());
    for (size_t i = 0; i < g.size(); ++i) g[i] = out[i] - target[i];
    app.step(1, rgb, g);
  }
  CHECK(app.apply(1, rgb)[0] == Approx(0.7f).margin(0.02));
  CHECK(app.apply(0, rgb) == rgb);
  CHECK(app.apply(2, rgb) == rgb);
  const std::string state = app.save();
  ViewAppearance back(3, 0.05, 0.0);
  back.load(state, "ck.bin");
  for (size_t v = 0; v < 3; ++v) CHECK(back.params(v) == app.params(v));
  ViewAppearance other(4, 0.05, 0.0);
  CHECK_THROWS_WITH(other.load(state, "ck.bin"), Catch::Contains("ck.bin") && Catch::Contains("3 views, the run trains 4"));
  CHECK_THROWS_WITH(back.load(state.substr(0, state.size() - 1), "ck.bin"), Catch::Contains("length"));
  std::string nan = state;
  const float bad = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan[8], &bad, 4);
  CHECK_THROWS_WITH(back.load(nan, "ck.bin"), Catch::Contains("view 0 is not finite"));
}

TEST_CASE("appearance: recentering moves the views' mean transform into the colors and changes no training render", "[appearance]") {
  ViewAppearance app(4, 0.05, 0.0);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-0.15f, 0.15f);
  for (size_t v = 0; v < 4; ++v)
    for (int k = 0; k < ViewAppearance::kParams; ++k) app.params(v)[size_t(k)] += u(rng) + (k == 0 || k == 4 || k == 8 ? 0.2f : 0.0f);
  GaussianModel m;
  m.resize(5);
  std::uniform_real_distribution<float> sh(-0.6f, 0.6f);
  for (float& x : m.group(ParamGroup::ShCoeffs)) x = sh(rng);
  // Colors of every Gaussian in some view directions, through each view's transform, before and after.
  auto colors = [](const GaussianModel& g, const glm::vec3& dir) {
    float Y[16];
    shBasis(dir.x, dir.y, dir.z, 3, Y);
    std::vector<float> rgb;
    for (size_t i = 0; i < g.count; ++i)
      for (int c = 0; c < 3; ++c) {
        float s = 0.5f;
        for (int k = 0; k < 16; ++k) s += Y[k] * g.group(ParamGroup::ShCoeffs)[(i * 16 + size_t(k)) * 3 + size_t(c)];
        rgb.push_back(s);
      }
    return rgb;
  };
  const std::vector<glm::vec3> dirs = {glm::normalize(glm::vec3(1, 2, 3)), glm::normalize(glm::vec3(-1, 0.5f, 0.2f))};
  std::vector<std::vector<float>> before;
  for (size_t v = 0; v < 4; ++v)
    for (const auto& d : dirs) before.push_back(app.apply(v, colors(m, d)));
  REQUIRE(app.recenter(m));
  size_t j = 0;
  for (size_t v = 0; v < 4; ++v)
    for (const auto& d : dirs) {
      const auto after = app.apply(v, colors(m, d));
      for (size_t k = 0; k < after.size(); ++k) CHECK(after[k] == Approx(before[j][k]).margin(1e-5));
      ++j;
    }
  for (int k = 0; k < ViewAppearance::kParams; ++k) {
    double mean = 0;
    for (size_t v = 0; v < 4; ++v) mean += app.params(v)[size_t(k)] / 4.0;
    CHECK(mean == Approx(k == 0 || k == 4 || k == 8 ? 1.0 : 0.0).margin(1e-6));
  }
  // A singular mean transform is left alone.
  ViewAppearance flat(2, 0.05, 0.0);
  for (size_t v = 0; v < 2; ++v) std::fill(flat.params(v).begin(), flat.params(v).begin() + 9, 0.0f);
  const GaussianModel kept = m;
  CHECK_FALSE(flat.recenter(m));
  CHECK(m.group(ParamGroup::ShCoeffs) == kept.group(ParamGroup::ShCoeffs));
}
