// fit end to end on real data: quality bounds, determinism, resume.
#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "engine/io/dataset.h"
#include "engine/train/evaluate.h"
#include "engine/train/trainer.h"
#include "tests/gpu_fixture.h"
#include "tests/shared_data.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
std::string readBytes(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), {});
}
fs::path runDir(const std::string& name) {
  fs::path p = fs::temp_directory_path() / ("splatrel_fit_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p;
}
FitOptions shortOptions(int steps) {
  FitOptions o;
  o.steps = steps;
  o.initPoints = 8000;
  o.maxGaussians = 40000;
  o.shInterval = 250;
  o.shDegree = 2;
  o.refineStart = 150;
  o.refineEvery = 100;
  o.resetEvery = 100000;
  o.checkpointEvery = 0;
  o.logEvery = 1000000;
  return o;
}
std::vector<View> every(const std::vector<View>& v, size_t k) {
  std::vector<View> out;
  for (size_t i = 0; i < v.size(); i += k) out.push_back(v[i]);
  return out;
}
}  // namespace

TEST_CASE("fit on lego-200 (short) reaches its PSNR bound on held-out views", "[fit]") {
  REQUIRE_SHARED_DATA(dir, "lego-200");
  DatasetOptions d;
  d.downscale = 2;
  Dataset ds = loadDataset(dir, d);
  VulkanContext& ctx = test::gpu();
  fs::path run = runDir("lego");
  FitOptions o = shortOptions(600);
  Trainer t(ctx, ds, o, run.string());
  auto test = every(ds.test, 8);
  double before = evaluateViews(ctx, t.model(), 0, test, o.background).meanPsnr;
  auto t0 = std::chrono::steady_clock::now();
  t.run();
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EvalResult r = evaluateViews(ctx, t.model(), o.shDegree, test, o.background);
  WARN("lego-200 at 100x100, 600 steps: test PSNR " << r.meanPsnr << " dB (from " << before << "), SSIM " << r.meanSsim
                                                   << ", " << t.model().count << " Gaussians, " << secs << " s");
  CHECK(r.meanPsnr >= 17.5);  // measured 18.8 dB (lavapipe, 2 cores)
  CHECK(r.meanPsnr > before + 8.0);
  CHECK(fs::exists(run / "point_cloud.ply"));
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(run);
}

TEST_CASE("fit on beer-colmap (real capture, COLMAP binary) improves over its first 500 steps", "[fit]") {
  REQUIRE_SHARED_DATA(dir, "beer-colmap");
  DatasetOptions d;
  d.downscale = 8;
  Dataset ds = loadDataset(dir, d);
  VulkanContext& ctx = test::gpu();
  fs::path run = runDir("beer");
  FitOptions o = shortOptions(500);
  o.background = glm::vec3(0.0f);
  Trainer t(ctx, ds, o, run.string());
  double before = evaluateViews(ctx, t.model(), 0, ds.test, o.background).meanPsnr;
  t.run();
  double after = evaluateViews(ctx, t.model(), o.shDegree, ds.test, o.background).meanPsnr;
  WARN("beer-colmap at 90x160: test PSNR " << before << " -> " << after << " dB after 500 steps, " << t.model().count << " Gaussians");
  CHECK(after > before + 3.0);
  fs::remove_all(run);
}

TEST_CASE("same seed gives byte-identical PLY, resume continues to the same result", "[fit][determinism]") {
  REQUIRE_SHARED_DATA(dir, "lego-200");
  DatasetOptions d;
  d.downscale = 4;
  Dataset ds = loadDataset(dir, d);
  ds.test.clear();
  VulkanContext& ctx = test::gpu();
  FitOptions o = shortOptions(260);
  o.refineStart = 60;
  o.refineEvery = 50;
  o.resetEvery = 200;  // exercise the opacity reset too
  o.initPoints = 3000;
  fs::path a = runDir("a"), b = runDir("b");
  { Trainer t(ctx, ds, o, a.string()); t.run(); }
  { Trainer t(ctx, ds, o, b.string()); t.run(); }
  const std::string pa = readBytes(a / "point_cloud.ply"), pb = readBytes(b / "point_cloud.ply");
  REQUIRE(pa.size() > 1000);
  CHECK(pa == pb);
  // Resume: a run with checkpoints every 130 steps, interrupted at step 170, continued by a fresh trainer.
  fs::path e = runDir("e");
  o.checkpointEvery = 130;
  {
    Trainer t(ctx, ds, o, e.string());
    t.run({}, 170);
    CHECK_FALSE(fs::exists(e / "point_cloud.ply"));
  }
  {
    Trainer t(ctx, ds, o, e.string());
    REQUIRE(t.resume());
    CHECK(t.step() == 130);
    t.run();
  }
  CHECK(readBytes(e / "point_cloud.ply") == pa);
  CHECK(ctx.validationMessages() == 0);
  for (auto& p : {a, b, e}) fs::remove_all(p);
}
