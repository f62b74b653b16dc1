// fit end to end on real data: quality bounds, determinism, resume.
#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "engine/io/dataset.h"
#include "fields/scene/scene_dataset.h"
#include "engine/train/evaluate.h"
#include "engine/train/fit_preset.h"
#include "engine/train/trainer.h"
#include "tests/gpu_fixture.h"
#include "tests/shared_data.h"
#include "tests/temp_dir.h"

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

TEST_CASE("fit on lego-200 (short) reaches its PSNR bound on held-out views", "[fit][slow]") {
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
  WARN("lego-200 at 100x100, 600 steps: test PSNR " << r.meanPsnr << " dB (from " << before << "), SSIM " << r.meanSsim << ", "
                                                    << t.model().count << " Gaussians, " << secs << " s");
  CHECK(r.meanPsnr >= 17.5);  // measured 18.8 dB (lavapipe, 2 cores)
  CHECK(r.meanPsnr > before + 8.0);
  CHECK(fs::exists(run / "point_cloud.ply"));
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(run);
}

TEST_CASE("fit on beer-colmap (real capture, COLMAP binary) reaches its PSNR floor on held-out views", "[fit][slow]") {
  REQUIRE_SHARED_DATA(dir, "beer-colmap");
  DatasetOptions d;
  d.downscale = 8;  // 90x160; the every-8th-image split of the CLI: 62 train, 9 test views
  Dataset ds = loadDataset(dir, d);
  REQUIRE(ds.test.size() == 9);
  VulkanContext& ctx = test::gpu();
  fs::path run = runDir("beer");
  FitOptions o;  // the CLI's defaults, as `splatrel fit beer-colmap --downscale 8 --steps 1500` runs them
  o.steps = 1500;
  o.checkpointEvery = 0;
  o.logEvery = 1000000;
  applyPreset(o, ds, {"steps"});
  REQUIRE(o.preset == "capture");  // JPEG photos: mcmc, learned background
  Trainer t(ctx, ds, o, run.string());
  double before = evaluateViews(ctx, t.model(), 0, ds.test, t.background()).meanPsnr;
  t.run();
  EvalResult r = evaluateViews(ctx, t.model(), o.shDegree, ds.test, t.background());
  WARN("beer-colmap at 90x160, 1500 steps: test PSNR " << before << " -> " << r.meanPsnr << " dB, SSIM " << r.meanSsim << ", "
                                                       << t.model().count << " Gaussians");
  CHECK(r.meanPsnr >= 24.6);  // capture preset: 25.11 dB, SSIM 0.867, 13.2k Gaussians (classic: 25.00 / 0.863, 13.6k)
  CHECK(r.meanSsim >= 0.84);
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(run);
}

TEST_CASE("fit on beer-colmap without its SfM points (random initialization) reaches its PSNR floor", "[fit][slow]") {
  // A capture with transforms.json and no point cloud starts from random points: the case issue 34 found a loss
  // on. `splatrel fit beer-colmap --downscale 8 --steps 1000 --init random --init-points 10000` (the capture preset).
  REQUIRE_SHARED_DATA(dir, "beer-colmap");
  DatasetOptions d;
  d.downscale = 8;
  Dataset ds = loadDataset(dir, d);
  REQUIRE(ds.test.size() == 9);
  VulkanContext& ctx = test::gpu();
  fs::path run = runDir("beer_random");
  FitOptions o;
  o.steps = 1000;
  o.init = "random";
  o.initPoints = 10000;
  o.checkpointEvery = 0;
  o.logEvery = 1000000;
  applyPreset(o, ds, {"steps", "init", "init_points"});
  REQUIRE(o.preset == "capture");
  Trainer t(ctx, ds, o, run.string());
  t.run();
  EvalResult r = evaluateViews(ctx, t.model(), o.shDegree, ds.test, t.background());
  WARN("beer-colmap at 90x160 from 10k random points, 1000 steps: test PSNR " << r.meanPsnr << " dB, SSIM " << r.meanSsim << ", "
                                                                              << t.model().count << " Gaussians");
  CHECK(r.meanPsnr >= 22.6);  // capture preset: 23.08 dB, SSIM 0.823, 14.4k Gaussians (classic: 22.53 / 0.805, 10.9k; docs/perf.md)
  CHECK(r.meanSsim >= 0.80);
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(run);
}

TEST_CASE("same seed gives byte-identical PLY, resume continues to the same result", "[fit][determinism][slow]") {
  REQUIRE_SHARED_DATA(dir, "lego-200");
  // The default strategy; then MCMC with random backgrounds (lego's RGBA images re-composited), per-view
  // appearance and the 3D filter, whose states the checkpoint carries.
  const int variant = GENERATE(0, 1, 2);
  const bool realCapture = variant == 1;
  INFO((realCapture    ? "mcmc, random background, affine appearance, 3D filter"
        : variant == 2 ? "default strategy with absgrad and a learned background"
                       : "default strategy"));
  DatasetOptions d;
  d.downscale = 4;
  d.keepAlpha = realCapture;
  Dataset ds = loadDataset(dir, d);
  ds.test.clear();
  if (realCapture) REQUIRE(ds.train[0].alpha.size() == size_t(ds.train[0].camera.width) * ds.train[0].camera.height);
  VulkanContext& ctx = test::gpu();
  FitOptions o = shortOptions(260);
  o.refineStart = 60;
  o.refineEvery = 50;
  o.resetEvery = 200;  // exercise the opacity reset too
  o.initPoints = 3000;
  if (variant == 2) {  // lego's images composited over white, without their alpha: photos as far as the fit knows
    o.absgrad = true;
    o.gradThreshold = 0.0008;
    o.learnBackground = true;
    o.background = glm::vec3(0.6f);  // learned from gray toward the photos' white
  }
  if (realCapture) {
    o.strategy = "mcmc";
    o.maxGaussians = 4000;  // grows 5% per refinement up to here
    o.randomBackground = true;
    o.appearance = "affine";
    o.filter3d = true;
    FitOptions l = o;  // images with see-through pixels: their background is chosen, not learned
    l.randomBackground = false;
    l.learnBackground = true;
    CHECK_THROWS_WITH(Trainer(ctx, ds, l, runDir("l").string()), Catch::Contains("--learn-background: the images have see-through pixels"));
  }
  if (variant == 0) {  // ray seeds need the point cloud lego does not have: refused, naming the flag
    FitOptions r = o;
    r.initRays = 100;
    CHECK_THROWS_WITH(Trainer(ctx, ds, r, runDir("r").string()), Catch::Contains("--init-rays needs the dataset's point cloud"));
  }
  fs::path a = runDir("a"), b = runDir("b");
  glm::vec3 learned(0.0f);
  {
    Trainer t(ctx, ds, o, a.string());
    t.run();
    learned = t.background();
  }
  {
    Trainer t(ctx, ds, o, b.string());
    t.run();
  }
  if (o.learnBackground) {
    INFO("learned " << learned.x << ", " << learned.y << ", " << learned.z);
    for (int k = 0; k < 3; ++k) CHECK(learned[k] > 0.75f);
  } else {
    CHECK(learned == o.background);
  }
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
    CHECK(t.background() == learned);
  }
  CHECK(readBytes(e / "point_cloud.ply") == pa);
  CHECK(ctx.validationMessages() == 0);
  for (auto& p : {a, b, e}) fs::remove_all(p);
}

TEST_CASE("the refinement schedule leaves the last fifth of every run to optimization", "[fit][schedule]") {
  FitOptions o;  // defaults: refine from 500, every 100, reset every 3000, stop at 15000
  for (int steps : {100, 600, 2900, 3000, 3100, 3750, 3800, 6000, 7000, 9000, 15000, 30000, 40000}) {
    o.steps = steps;
    RefineSchedule r = RefineSchedule::of(o);
    INFO("steps " << steps);
    CHECK(r.end <= steps - steps / 5);
    CHECK(r.end <= o.refineStop);
    for (int s = 1; s <= steps; ++s) {
      if (s >= steps - steps / 5 || s >= o.refineStop) {
        CHECK_FALSE(r.refines(s));
        CHECK_FALSE(r.resets(s));
        CHECK_FALSE(r.gathers(s));
      }
    }
  }
  o.steps = 3000;  // the beer-colmap case: the reset at the last step is gone
  CHECK_FALSE(RefineSchedule::of(o).resets(3000));
  o.steps = 7000;
  CHECK(RefineSchedule::of(o).resets(3000));
  CHECK_FALSE(RefineSchedule::of(o).resets(6000));
  CHECK(RefineSchedule::of(o).refines(5500));
  o.steps = 30000;  // long runs keep 3DGS' schedule: resets at 3000 .. 12000, refinement until 15000
  CHECK(RefineSchedule::of(o).resets(12000));
  CHECK_FALSE(RefineSchedule::of(o).resets(15000));
  CHECK(RefineSchedule::of(o).refines(14900));
  CHECK_FALSE(RefineSchedule::of(o).refines(15000));
}

TEST_CASE("a fit whose step count is the opacity reset interval scores like one 100 steps shorter", "[fit][schedule][slow]") {
  VulkanContext& ctx = test::gpu();
  fs::path dir = test::freshTempDir("fit_reset");
  SceneDatasetOptions so;
  so.views = 24;
  so.width = so.height = 64;
  so.teacher = false;
  writeSceneDataset(ctx, loadGltfScene((fs::path(SPLATREL_SOURCE_DIR) / "assets/scenes/living_room.gltf").string()), so,
                    (dir / "data").string());
  DatasetOptions d;
  d.testEvery = 6;
  Dataset ds = loadDataset((dir / "data").string(), d);
  REQUIRE(ds.test.size() == 4);
  double psnr[2];
  size_t count[2];
  for (int k = 0; k < 2; ++k) {
    FitOptions o = shortOptions(k == 0 ? 400 : 300);
    o.refineStart = 100;
    o.refineEvery = 50;
    o.resetEvery = 400;  // the longer run ends on a multiple of the reset interval
    Trainer t(ctx, ds, o, (dir / ("run" + std::to_string(k))).string());
    t.run();
    psnr[k] = evaluateViews(ctx, t.model(), o.shDegree, ds.test, o.background).meanPsnr;
    count[k] = t.model().count;
  }
  WARN("living_room at 64x64: 400 steps (reset interval 400) " << psnr[0] << " dB, " << count[0] << " Gaussians; 300 steps " << psnr[1]
                                                               << " dB, " << count[1] << " Gaussians");
  CHECK(psnr[0] >= psnr[1] - 0.5);
  CHECK(psnr[1] > 18.0);
  CHECK(ctx.validationMessages() == 0);
  fs::remove_all(dir);
}
