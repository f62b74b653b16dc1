// L1 + SSIM loss: values and the analytic gradient against finite differences.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "engine/optim/image_loss.h"

using namespace splatrel;

TEST_CASE("SSIM of an image with itself is 1 and drops with noise", "[loss]") {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> a(20 * 17 * 3), b;
  for (auto& x : a) x = u(rng);
  CHECK(ssim(a, a, 20, 17) == Approx(1.0).epsilon(1e-9));
  b = a;
  for (auto& x : b) x += 0.8f * (u(rng) - 0.5f);
  CHECK(ssim(a, b, 20, 17) < 0.9);
}

TEST_CASE("loss gradient matches finite differences", "[loss]") {
  const int W = 13, H = 11;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> r(W * H * 3), t(W * H * 3);
  for (auto& x : r) x = u(rng);
  for (auto& x : t) x = u(rng);
  std::vector<float> g;
  photometricLoss(r, t, W, H, 0.2, &g);
  int bad = 0, n = 0;
  for (size_t i = 0; i < r.size(); i += 7) {
    const float x0 = r[i], h = 1e-3f;
    r[i] = x0 + h;
    double lp = photometricLoss(r, t, W, H, 0.2, nullptr).loss;
    r[i] = x0 - h;
    double lm = photometricLoss(r, t, W, H, 0.2, nullptr).loss;
    r[i] = x0;
    double fd = (lp - lm) / (2 * h);
    ++n;
    if (std::abs(fd - g[i]) > 2e-2 * std::abs(fd) + 1e-6) ++bad;
  }
  CHECK(bad <= n / 100);
}

TEST_CASE("loss on an image large enough to be split over threads: reused scratch, fresh call and FD agree", "[loss]") {
  const int W = 150, H = 131;  // over the size from which the SSIM passes run on several threads
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> r(W * H * 3), t(W * H * 3);
  for (size_t i = 0; i < r.size(); ++i) {
    t[i] = u(rng);
    r[i] = std::clamp(t[i] + 0.3f * (u(rng) - 0.5f), 0.0f, 1.0f);
  }
  std::vector<float> fresh, reused, small;
  const LossValue a = photometricLoss(r, t, W, H, 0.2, &fresh);
  SsimScratch scratch;
  std::vector<float> rs(40 * 30 * 3, 0.25f), ts(40 * 30 * 3, 0.5f);
  photometricLoss(rs, ts, 40, 30, 0.2, &small, &scratch);  // the scratch first at another size
  const LossValue b = photometricLoss(r, t, W, H, 0.2, &reused, &scratch);
  CHECK(a.loss == b.loss);
  CHECK(a.ssim == ssim(r, t, W, H, nullptr, &scratch));
  REQUIRE(fresh.size() == reused.size());
  CHECK(fresh == reused);
  int bad = 0, n = 0;
  for (size_t i = 5; i < r.size(); i += 997) {
    const float x0 = r[i], h = 1e-3f;
    r[i] = x0 + h;
    const double lp = photometricLoss(r, t, W, H, 0.2, nullptr, &scratch).loss;
    r[i] = x0 - h;
    const double lm = photometricLoss(r, t, W, H, 0.2, nullptr, &scratch).loss;
    r[i] = x0;
    const double fd = (lp - lm) / (2 * h);
    ++n;
    if (std::abs(fd - fresh[i]) > 2e-2 * std::abs(fd) + 1e-8) ++bad;
  }
  CHECK(n >= 50);
  CHECK(bad <= 1);
}
