// The learned background (engine/optim/learned_background.h): its gradient through the device rasterizer and the
// training loss against central differences, Adam fitting a photo's color where nothing covers it, the checkpoint
// state and its refusals.
#include <catch2/catch.hpp>

#include <cstring>
#include <random>

#include "engine/optim/image_loss.h"
#include "engine/optim/learned_background.h"
#include "engine/raster/splat_rasterizer.h"
#include "tests/gpu_fixture.h"
#include "tests/random_scenes.h"

using namespace splatrel;

namespace {
std::vector<float> rgbOf(const std::vector<float>& rgbt) {
  std::vector<float> rgb(rgbt.size() / 4 * 3);
  for (size_t p = 0; p < rgbt.size() / 4; ++p)
    for (int k = 0; k < 3; ++k) rgb[p * 3 + size_t(k)] = rgbt[p * 4 + size_t(k)];
  return rgb;
}
}  // namespace

TEST_CASE("learned background: dL/dbg through the rasterizer and the training loss matches finite differences", "[background][gradients]") {
  VulkanContext& ctx = test::gpu();
  const Camera cam = test::testCamera(64, 48);
  // Sparse and faint: part of every pixel's light reaches the background.
  GaussianModel m = test::randomScene(60, 0, 17);
  for (float& o : m.group(ParamGroup::OpacityLogits)) o -= 1.5f;
  for (float& s : m.group(ParamGroup::LogScales)) s -= 1.0f;
  GaussianDeviceArrays params(ctx, "p.");
  params.upload(m);
  SplatRasterizer r(ctx, 0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const size_t P = size_t(cam.width) * cam.height;
  std::vector<float> target(P * 3);
  for (float& t : target) t = u(rng);
  auto render = [&](const glm::vec3& bg) {
    r.forward(cam, params, m.count, 3, bg);
    return r.readRgbT();
  };
  const glm::vec3 bg(0.35f, 0.6f, 0.8f);
  const std::vector<float> rgbt = render(bg);
  double seen = 0;
  for (size_t p = 0; p < P; ++p) seen += rgbt[p * 4 + 3];
  INFO("mean transmittance " << seen / double(P));
  REQUIRE(seen / double(P) > 0.2);   // the background shows
  REQUIRE(seen / double(P) < 0.95);  // and so do the Gaussians
  for (double lambda : {0.0, 0.2, 1.0}) {
    std::vector<float> grad;
    photometricLoss(rgbOf(rgbt), target, cam.width, cam.height, lambda, &grad);
    const glm::dvec3 g = LearnedBackground::gradient(grad, rgbt);
    for (int k = 0; k < 3; ++k) {
      const float h = 1e-3f;
      glm::vec3 a = bg, b = bg;
      a[k] += h;
      b[k] -= h;
      const double la = photometricLoss(rgbOf(render(a)), target, cam.width, cam.height, lambda, nullptr).loss;
      const double lb = photometricLoss(rgbOf(render(b)), target, cam.width, cam.height, lambda, nullptr).loss;
      INFO("lambda " << lambda << ", channel " << k);
      CHECK(g[k] == Approx((la - lb) / (2.0 * h)).epsilon(2e-2).margin(1e-4));
    }
  }
  CHECK_THROWS(LearnedBackground::gradient(std::vector<float>(5), rgbt));
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("learned background: Adam takes the photos' color where nothing covers them, the state round-trips, damaged state is refused",
          "[background]") {
  VulkanContext& ctx = test::gpu();
  const Camera cam = test::testCamera(24, 16);
  GaussianModel m = test::randomScene(8, 0, 5);  // a few Gaussians over a photo whose uncovered part is one color
  GaussianDeviceArrays params(ctx, "p.");
  params.upload(m);
  SplatRasterizer r(ctx, 0);
  const glm::vec3 photo(0.2f, 0.55f, 0.05f);
  LearnedBackground bg(glm::vec3(1.0f), 0.02);
  const size_t P = size_t(cam.width) * cam.height;
  for (int s = 0; s < 300; ++s) {
    r.forward(cam, params, m.count, 0, bg.color());
    const std::vector<float> rgbt = r.readRgbT();
    std::vector<float> target = rgbOf(rgbt);  // the Gaussians as they are, the photo's color where they leave light
    for (size_t p = 0; p < P; ++p)
      for (int k = 0; k < 3; ++k) target[p * 3 + size_t(k)] += rgbt[p * 4 + 3] * (photo[k] - bg.color()[k]);
    std::vector<float> grad;
    photometricLoss(rgbOf(rgbt), target, cam.width, cam.height, 0.2, &grad);
    bg.step(LearnedBackground::gradient(grad, rgbt));
  }
  for (int k = 0; k < 3; ++k) CHECK(bg.color()[k] == Approx(photo[k]).margin(0.02));
  // Clamped to [0, 1] whatever the gradient says.
  LearnedBackground pushed(glm::vec3(0.99f), 0.1);
  for (int s = 0; s < 20; ++s) pushed.step(glm::dvec3(-1.0));
  CHECK(pushed.color() == glm::vec3(1.0f));
  const std::string state = bg.save();
  REQUIRE(state.size() == 44);
  LearnedBackground back;
  back.load(state, "ck.bin");
  CHECK(back.color() == bg.color());
  CHECK(back.save() == state);
  CHECK_THROWS_WITH(back.load(state.substr(0, 40), "ck.bin"), Catch::Contains("ck.bin") && Catch::Contains("40 bytes, not 44"));
  std::string out = state;
  const float two = 2.0f;
  std::memcpy(&out[4], &two, 4);
  CHECK_THROWS_WITH(back.load(out, "ck.bin"), Catch::Contains("not in [0, 1]"));
  CHECK(back.color() == bg.color());  // a refused state changes nothing
  CHECK(ctx.validationMessages() == 0);
}
