// Every gradient of the device backward against central finite differences of the double-precision reference.
#include <catch2/catch.hpp>

#include <cstdlib>

#include <algorithm>
#include <cmath>
#include <random>

#include "engine/raster/reference_rasterizer.h"
#include "engine/raster/splat_rasterizer.h"
#include "tests/gpu_fixture.h"
#include "tests/random_scenes.h"

using namespace splatrel;

namespace {
// L = sum over pixels of weights . outputs, so dL/doutputs = weights.
struct LossWeights {
  std::vector<double> rgb, alpha, depth, feat;
};

double weightedLoss(const ReferenceImage& img, const LossWeights& w) {
  double L = 0;
  for (size_t i = 0; i < img.rgb.size(); ++i) L += w.rgb[i] * img.rgb[i];
  for (size_t i = 0; i < img.alpha.size(); ++i) L += w.alpha[i] * img.alpha[i] + w.depth[i] * img.depth[i];
  for (size_t i = 0; i < img.features.size(); ++i) L += w.feat[i] * img.features[i];
  return L;
}

struct GroupStats {
  double median = 0, within = 0;
  size_t count = 0;
};

void checkGradients(size_t n, uint32_t C, int degree, uint32_t seed, RasterKernels kernels, const RasterOptions& options = {}) {
  VulkanContext& ctx = test::gpu();
  Camera cam = test::testCamera(48, 40);
  GaussianModel m = test::randomScene(n, C, seed);
  const glm::vec3 bg(0.3f, 0.6f, 0.1f);
  const size_t P = size_t(cam.width) * cam.height;
  std::mt19937 rng(seed + 100);
  std::uniform_real_distribution<double> u(-1, 1);
  LossWeights w;
  w.rgb.resize(P * 3);
  w.alpha.resize(P);
  w.depth.resize(P);
  w.feat.resize(P * C);
  for (auto* v : {&w.rgb, &w.alpha, &w.depth, &w.feat})
    for (auto& x : *v) x = u(rng);
  for (auto& x : w.depth) x *= 0.2;  // depth values are larger than colors

  GaussianDeviceArrays params(ctx, "p."), grads(ctx, "g.");
  params.upload(m);
  SplatRasterizer r(ctx, C, kernels, true, options);
  r.forward(cam, params, n, degree, bg);
  PixelGrads pg;
  pg.rgba.resize(P * 4);
  pg.depth.resize(P);
  pg.features.resize(P * C);
  for (size_t p = 0; p < P; ++p) {
    for (int k = 0; k < 3; ++k) pg.rgba[p * 4 + k] = float(w.rgb[p * 3 + k]);
    pg.rgba[p * 4 + 3] = float(w.alpha[p]);
    pg.depth[p] = float(w.depth[p]);
  }
  for (size_t i = 0; i < P * C; ++i) pg.features[i] = float(w.feat[i]);
  r.backward(params, pg, grads);
  GaussianModel g = m;
  r.downloadGrads(grads, m, g);

  ReferenceParams ref = ReferenceParams::fromModel(m);
  const glm::dvec3 bgd(bg);
  const int nk = (degree + 1) * (degree + 1);
  for (int gi = 0; gi < kParamGroups; ++gi) {
    ParamGroup group = ParamGroup(gi);
    const size_t width = m.width(group);
    std::vector<double> rel;
    double maxFd = 0;
    std::vector<std::pair<double, double>> pairs;  // (analytic, finite difference)
    for (size_t i = 0; i < n; ++i)
      for (size_t k = 0; k < width; ++k) {
        if (group == ParamGroup::ShCoeffs && int(k / 3) >= nk) continue;  // coefficients above the degree are unused
        double& x = ref.data[gi][i * width + k];
        const double x0 = x, h = 1e-5 * std::max(1.0, std::abs(x0));
        x = x0 + h;
        double Lp = weightedLoss(referenceRender(cam, ref, degree, bgd), w);
        x = x0 - h;
        double Lm = weightedLoss(referenceRender(cam, ref, degree, bgd), w);
        x = x0;
        double fd = (Lp - Lm) / (2 * h);
        pairs.push_back({g.data[gi][i * width + k], fd});
        maxFd = std::max(maxFd, std::abs(fd));
      }
    if (pairs.empty()) continue;
    // Entries far below the group's largest gradient are compared on an absolute floor.
    const double floor = 1e-4 * maxFd + 1e-9;
    for (auto [a, f] : pairs) rel.push_back(std::abs(a - f) / std::max({std::abs(a), std::abs(f), floor}));
    std::sort(rel.begin(), rel.end());
    GroupStats s;
    s.count = rel.size();
    s.median = rel[rel.size() / 2];
    s.within = double(std::count_if(rel.begin(), rel.end(), [](double e) { return e <= 1e-2; })) / double(rel.size());
    INFO("group " << paramGroupName(group) << ": " << s.count << " entries, median rel err " << s.median
                  << ", within 1e-2: " << 100 * s.within << "%, worst " << rel.back() << ", max |fd| " << maxFd);
    CHECK(maxFd > 0);
    CHECK(s.median < 1e-3);
    CHECK(s.within >= 0.99);
  }
  CHECK(ctx.validationMessages() == 0);
}
}  // namespace

// Both kernel sets on every device that can run them: the tile kernels are the ones GPUs run.
void checkBothKernels(size_t n, uint32_t C, int degree, uint32_t seed) {
  SECTION("tile kernels") { checkGradients(n, C, degree, seed, RasterKernels::Tile); }
  if (SplatRasterizer::subgroupKernelsSupported(test::gpu())) {
    RasterOptions o;
    SECTION("subgroup kernels, binning 8x8") {
      o.tileSize = 8;
      checkGradients(n, C, degree, seed, RasterKernels::Subgroup, o);
    }
    // 16x16 binning is what devices with 16-lane subgroups get: several blocks per tile, each with its own slots.
    SECTION("subgroup kernels binning 16x16 tiles") {
      o.tileSize = 16;
      checkGradients(n, C, degree, seed, RasterKernels::Subgroup, o);
    }
    SECTION("slots over the buffer limit: 16x16 binning, then one block per tile") {
      o.slotLimit = 1;
      checkGradients(n, C, degree, seed, RasterKernels::Subgroup, o);
    }
    SECTION("subgroup kernels binning 16x16 tiles, one block per tile (the fallback when slots would not fit)") {
      o.tileSize = 16;
      o.oneBlockBackward = true;
      checkGradients(n, C, degree, seed, RasterKernels::Subgroup, o);
    }
  }
}

TEST_CASE("gradients match finite differences (features, SH degree 3)", "[gradients]") { checkBothKernels(14, 8, 3, 11); }
TEST_CASE("gradients match finite differences (no features, SH degree 1)", "[gradients]") { checkBothKernels(20, 0, 1, 12); }
TEST_CASE("gradients match finite differences (16 features, SH degree 2)", "[gradients]") { checkBothKernels(10, 16, 2, 13); }
// C = 5: the subgroup kernels fetch features as float texels (vec4 texels where C is a multiple of 4).
TEST_CASE("gradients match finite differences (5 features, SH degree 1)", "[gradients]") { checkBothKernels(12, 5, 1, 14); }

namespace {
// The detached backward: features get their full gradients, the geometry only those of color and depth.
void checkDetached(RasterKernels kernels) {
  VulkanContext& ctx = test::gpu();
  const uint32_t C = 8;
  Camera cam = test::testCamera(48, 40);
  GaussianModel m = test::randomScene(30, C, 21);
  const size_t P = size_t(cam.width) * cam.height;
  PixelGrads full = test::randomPixelGrads(P, C, 5);
  PixelGrads noFeatures = full;
  std::fill(noFeatures.features.begin(), noFeatures.features.end(), 0.0f);
  GaussianDeviceArrays params(ctx, "p."), grads(ctx, "g.");
  params.upload(m);
  auto run = [&](bool toGeometry, const PixelGrads& pg) {
    SplatRasterizer r(ctx, C, kernels, toGeometry);
    r.forward(cam, params, m.count, 1, glm::vec3(0.5f));
    r.backward(params, pg, grads);
    GaussianModel g = m;
    r.downloadGrads(grads, m, g);
    return g;
  };
  GaussianModel detached = run(false, full), colorOnly = run(true, noFeatures), joint = run(true, full);
  for (int gi = 0; gi < kParamGroups; ++gi) {
    INFO("group " << paramGroupName(ParamGroup(gi)));
    if (ParamGroup(gi) == ParamGroup::Features) {
      CHECK(detached.data[gi] == joint.data[gi]);
      CHECK(std::any_of(detached.data[gi].begin(), detached.data[gi].end(), [](float v) { return v != 0.0f; }));
    } else {
      CHECK(detached.data[gi] == colorOnly.data[gi]);
      if (ParamGroup(gi) == ParamGroup::Means) CHECK(detached.data[gi] != joint.data[gi]);  // the features did reach alpha there
    }
  }
  CHECK(ctx.validationMessages() == 0);
}
}  // namespace

TEST_CASE("features detached from the geometry: feature gradients as joint, geometry as color-only", "[gradients]") {
  SECTION("tile kernels") { checkDetached(RasterKernels::Tile); }
  if (SplatRasterizer::subgroupKernelsSupported(test::gpu())) {
    SECTION("subgroup kernels") { checkDetached(RasterKernels::Subgroup); }
  }
}
// 64 channels: what the conditioned field design renders (4 queries x 16).
TEST_CASE("gradients match finite differences (64 features, SH degree 0)", "[gradients]") { checkBothKernels(8, 64, 0, 15); }
