// The MCMC strategy's operations (engine/train/mcmc.h) alone: the relocation rule, relocation of dead Gaussians,
// growth by opacity, the position noise and the regularization's gradients.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "engine/train/mcmc.h"

using namespace splatrel;

namespace {
float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }
float logit(float p) { return std::log(p / (1.0f - p)); }

GaussianModel model(const std::vector<float>& opacities) {
  GaussianModel m;
  m.resize(opacities.size());
  for (size_t i = 0; i < m.count; ++i) {
    for (int k = 0; k < 3; ++k) {
      m.group(ParamGroup::Means)[3 * i + k] = float(i) + 0.1f * float(k);
      m.group(ParamGroup::LogScales)[3 * i + k] = -2.0f + 0.1f * float(k);
    }
    m.group(ParamGroup::Quats)[4 * i] = 1.0f;
    m.group(ParamGroup::Quats)[4 * i + 1] = 0.3f;
    m.group(ParamGroup::OpacityLogits)[i] = logit(opacities[i]);
    m.group(ParamGroup::ShCoeffs)[48 * i] = float(i);
  }
  return m;
}
AdamMoments onesLike(const GaussianModel& m) {
  AdamMoments a;
  for (int g = 0; g < kParamGroups; ++g) a[size_t(g)][0] = a[size_t(g)][1] = std::vector<float>(m.data[size_t(g)].size(), 1.0f);
  return a;
}
}  // namespace

TEST_CASE("mcmc relocation: one copy is the Gaussian itself, n copies composite to its opacity", "[mcmc]") {
  for (float o : {0.01f, 0.3f, 0.5f, 0.9f, 0.999f}) {
    const auto one = mcmc::relocation(o, 1);
    CHECK(one.opacity == Approx(o));
    CHECK(one.scaleFactor == Approx(1.0f));
    for (int n : {2, 3, 10, 51}) {
      const auto r = mcmc::relocation(o, n);
      INFO("opacity " << o << ", " << n << " copies");
      CHECK(1 - std::pow(1 - double(r.opacity), n) == Approx(o).epsilon(1e-4));  // stacked, they are as opaque as it was
      CHECK(r.scaleFactor > 0.0f);
      CHECK(r.scaleFactor <= 1.0f + 1e-6f);
    }
  }
  // By hand: o = 0.5, two copies: o' = 1 - sqrt(0.5), factor 0.5 / (2 o' - o'^2 / sqrt 2).
  const double op = 1 - std::sqrt(0.5);
  CHECK(mcmc::relocation(0.5f, 2).scaleFactor == Approx(0.5 / (2 * op - op * op / std::sqrt(2.0))).epsilon(1e-5));
}

TEST_CASE("mcmc: dead Gaussians move onto live ones, growth follows opacity up to the cap, same seed same result", "[mcmc]") {
  const std::vector<float> ops{0.9f, 0.001f, 0.6f, 0.002f, 0.004f, 0.3f, 0.8f, 0.0001f};
  GaussianModel m = model(ops);
  AdamMoments mom = onesLike(m);
  std::mt19937 rng(3);
  CHECK(mcmc::relocateDead(m, mom, 0.005f, rng) == 4);
  CHECK(m.count == ops.size());
  for (size_t i = 0; i < m.count; ++i) {
    CHECK(sigmoid(m.group(ParamGroup::OpacityLogits)[i]) > 0.005f);
    // Every Gaussian is now one of the live ones (its color says which), drawn or kept.
    const int source = int(std::lround(m.group(ParamGroup::ShCoeffs)[48 * i]));
    CHECK(ops[size_t(source)] > 0.005f);
    if (source != int(i)) {  // a moved one starts its moments afresh, as does the one it was drawn from
      CHECK(mom[int(ParamGroup::Means)][0][3 * i] == 0.0f);
      CHECK(mom[int(ParamGroup::Means)][0][3 * size_t(source)] == 0.0f);
      CHECK(m.group(ParamGroup::Means)[3 * i] == m.group(ParamGroup::Means)[3 * size_t(source)]);
    }
  }
  GaussianModel again = model(ops);
  AdamMoments mom2 = onesLike(again);
  std::mt19937 rng2(3);
  mcmc::relocateDead(again, mom2, 0.005f, rng2);
  for (int g = 0; g < kParamGroups; ++g) CHECK(again.data[size_t(g)] == m.data[size_t(g)]);

  // Growth: 5% of 40 = 2 new ones; none past the cap.
  GaussianModel big = model(std::vector<float>(40, 0.5f));
  big.group(ParamGroup::OpacityLogits)[7] = logit(0.999f);  // by far the most likely to be drawn
  for (size_t i = 0; i < 40; ++i)
    if (i != 7) big.group(ParamGroup::OpacityLogits)[i] = logit(1e-4f);
  AdamMoments bm = onesLike(big);
  CHECK(mcmc::addByOpacity(big, bm, 1000, 0.05, 0.005f, rng) == 2);
  CHECK(big.count == 42);
  CHECK(bm[int(ParamGroup::Means)][0].size() == 42 * 3);
  CHECK(bm[int(ParamGroup::Means)][0][41 * 3] == 0.0f);
  for (size_t i : {size_t(40), size_t(41)}) CHECK(big.group(ParamGroup::ShCoeffs)[48 * i] == 7.0f);
  // The drawn one and its two copies share its opacity: stacked, as opaque as it was.
  const double o3 = sigmoid(big.group(ParamGroup::OpacityLogits)[7]);
  CHECK(1 - std::pow(1 - o3, 3) == Approx(0.999).epsilon(1e-3));
  CHECK(mcmc::addByOpacity(big, bm, 42, 0.05, 0.005f, rng) == 0);
}

TEST_CASE("mcmc: position noise moves the transparent and leaves the opaque, and the regularization's gradients", "[mcmc][gradients]") {
  GaussianModel m = model({0.9f, 0.005f, 0.5f, 0.01f});
  const GaussianModel before = m;
  std::mt19937 rng(1);
  mcmc::perturbPositions(m, 100.0, rng);
  auto moved = [&](size_t i) { return m.group(ParamGroup::Means)[3 * i] != before.group(ParamGroup::Means)[3 * i]; };
  CHECK_FALSE(moved(0));
  CHECK(moved(1));
  CHECK_FALSE(moved(2));
  CHECK(moved(3));

  GaussianModel r = model({0.9f, 0.2f, 0.5f});
  GaussianModel g = r;
  for (auto& v : g.data) std::fill(v.begin(), v.end(), 0.0f);
  const double wo = 0.3, ws = 0.7;
  mcmc::addRegularization(r, wo, ws, g);
  const double h = 1e-3;
  for (auto [group, i] : {std::pair{ParamGroup::OpacityLogits, size_t(1)}, std::pair{ParamGroup::LogScales, size_t(4)}}) {
    GaussianModel a = r, b = r, sink = g;
    a.group(group)[i] += float(h);
    b.group(group)[i] -= float(h);
    const double fd = (mcmc::addRegularization(a, wo, ws, sink) - mcmc::addRegularization(b, wo, ws, sink)) / (2 * h);
    INFO(paramGroupName(group) << " " << i);
    CHECK(g.group(group)[i] == Approx(fd).epsilon(2e-3));
  }
}
