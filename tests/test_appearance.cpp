// Per-view appearance transforms (engine/optim/appearance.h): the gradients against central differences, Adam
// moving only the stepped view, the checkpoint state round trip and its refusals.
#include <catch2/catch.hpp>

#include <cstring>
#include <limits>
#include <random>

#include "engine/optim/appearance.h"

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
