// Forward rasterizer against the plain CPU reference.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>

#include <unistd.h>

#include "engine/io/dataset.h"
#include "engine/optim/adam.h"
#include "engine/raster/reference_rasterizer.h"
#include "engine/train/trainer.h"
#include "fields/scene/scene_dataset.h"
#include "engine/raster/splat_rasterizer.h"
#include "tests/gpu_fixture.h"
#include "tests/random_scenes.h"
#include "tests/temp_dir.h"

using namespace splatrel;

namespace {
struct Diff {
  double rgb = 0, alpha = 0, depth = 0, feat = 0;
  double coverage = 0;  // mean reference alpha: the scene is really on screen
};

Diff compareForward(VulkanContext& ctx, const GaussianModel& m, const Camera& cam, int degree, RasterKernels kernels = RasterKernels::Auto,
                    const RasterOptions& options = {}) {
  glm::vec3 bg(0.2f, 0.5f, 0.9f);
  GaussianDeviceArrays params(ctx, "p.");
  params.upload(m);
  SplatRasterizer r(ctx, m.featureChannels, kernels, true, options);
  r.forward(cam, params, m.count, degree, bg);
  auto rgbt = r.readRgbT();
  auto depth = r.readDepth();
  auto feat = r.readFeatures();
  ReferenceImage ref = referenceRender(cam, ReferenceParams::fromModel(m), degree, glm::dvec3(bg));
  Diff d;
  size_t P = size_t(cam.width) * cam.height;
  for (size_t p = 0; p < P; ++p) {
    for (int k = 0; k < 3; ++k) d.rgb = std::max(d.rgb, std::abs(rgbt[p * 4 + k] - ref.rgb[p * 3 + k]));
    d.alpha = std::max(d.alpha, std::abs((1.0 - rgbt[p * 4 + 3]) - ref.alpha[p]));
    d.coverage += ref.alpha[p] / double(P);
    // Depth is a sum of w * z with z up to 6: compare relative to the depth scale.
    d.depth = std::max(d.depth, std::abs(depth[p] - ref.depth[p]) / 6.0);
    for (uint32_t c = 0; c < m.featureChannels; ++c)
      d.feat = std::max(d.feat, std::abs(feat[p * m.featureChannels + c] - ref.features[p * m.featureChannels + c]));
  }
  return d;
}
}  // namespace

TEST_CASE("forward render matches the CPU reference", "[rasterizer]") {
  VulkanContext& ctx = test::gpu();
  Camera cam = test::testCamera(64, 48);
  struct Case {
    size_t n;
    uint32_t C;
    test::SceneKind kind;
    int degree;
  };
  const Case cases[] = {
      {1, 0, test::SceneKind::Mixed, 0},       {10, 8, test::SceneKind::Mixed, 3},
      {1000, 0, test::SceneKind::Mixed, 3},    {1000, 16, test::SceneKind::Mixed, 1},
      {200, 0, test::SceneKind::OffScreen, 2}, {200, 0, test::SceneKind::NearPlane, 3},
      {200, 0, test::SceneKind::Thin, 3},      {50, 32, test::SceneKind::Large, 3},
      {300, 5, test::SceneKind::Mixed, 2},  // C not a multiple of 4: features as float texels (else vec4)
  };
  // The GPU kernels (also run here), and the subgroup kernels binning 8x8 (forced: on these random scenes the
  // rasterizer would often pick 16x16, which the next test case covers).
  std::vector<RasterKernels> kernels{RasterKernels::Tile};
  if (SplatRasterizer::subgroupKernelsSupported(ctx)) kernels.push_back(RasterKernels::Subgroup);
  RasterOptions eight;
  eight.tileSize = 8;
  {
    for (RasterKernels k : kernels) {
      uint32_t seed = 1;
      for (const Case& c : cases) {
        GaussianModel m = test::randomScene(c.n, c.C, seed++, c.kind);
        Diff d = compareForward(ctx, m, cam, c.degree, k, eight);
        INFO((k == RasterKernels::Tile ? "tile" : "subgroup")
             << " kernels, n=" << c.n << " C=" << c.C << " kind=" << int(c.kind) << " degree=" << c.degree << " coverage=" << d.coverage
             << " max diff rgb=" << d.rgb << " alpha=" << d.alpha << " depth=" << d.depth << " feat=" << d.feat);
        CHECK(d.coverage > (c.n == 1 ? 0.0005 : 0.02));
        CHECK(d.rgb <= 1e-4);
        CHECK(d.alpha <= 1e-4);
        CHECK(d.depth <= 1e-4);
        CHECK(d.feat <= 1e-4);
      }
    }
  }
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("image sizes that are not multiples of the tile size render fully", "[rasterizer]") {
  VulkanContext& ctx = test::gpu();
  Camera cam = test::testCamera(37, 23);
  GaussianModel m = test::randomScene(300, 0, 77);
  for (RasterKernels k : {RasterKernels::Tile, RasterKernels::Subgroup}) {  // subgroup: the binning it picks
    if (k == RasterKernels::Subgroup && !SplatRasterizer::subgroupKernelsSupported(ctx)) continue;
    Diff d = compareForward(ctx, m, cam, 2, k);
    CHECK(d.rgb <= 1e-4);
    CHECK(d.alpha <= 1e-4);
  }
  if (SplatRasterizer::subgroupKernelsSupported(ctx)) {  // the subgroup kernels binning 16x16 (16-lane devices)
    RasterOptions sixteen;
    sixteen.tileSize = 16;
    Diff d = compareForward(ctx, m, cam, 2, RasterKernels::Subgroup, sixteen);
    CHECK(d.rgb <= 1e-4);
    CHECK(d.alpha <= 1e-4);
  }
}

TEST_CASE("the sorts' layouts give the same render", "[rasterizer]") {
  // CPU drivers radix-sort with one subgroup per block (subgroup scans); GPUs with 256 invocations and shared-memory
  // scans, forced here so that lavapipe runs that path too; tile ids go through a counting sort where the grid is
  // small, else the radix sort. Stable sorts have one answer: the renders must be identical.
  VulkanContext& ctx = test::gpu();
  Camera cam = test::testCamera(64, 48);
  GaussianModel m = test::randomScene(3000, 0, 91);
  GaussianDeviceArrays params(ctx, "p.");
  params.upload(m);
  auto render = [&](const RasterOptions& o) {
    SplatRasterizer r(ctx, 0, RasterKernels::Auto, true, o);
    r.forward(cam, params, m.count, 3, glm::vec3(0.3f));
    return r.readRgbT();
  };
  const std::vector<float> base = render({});
  for (uint32_t threads : {256u, 16u}) {
    RasterOptions o;
    o.radixThreads = threads;
    INFO("radix invocations per block: " << threads);
    CHECK(render(o) == base);
  }
  // Tile ids by the radix sort (grids of more than COUNTING_SORT_BINS tiles) instead of the counting sort.
  for (uint32_t threads : {8u, 256u}) {
    RasterOptions o;
    o.radixTileSort = true;
    o.radixThreads = threads;
    INFO("tile ids by the radix sort, invocations per block: " << threads);
    CHECK(render(o) == base);
  }
  CHECK(compareForward(ctx, m, cam, 3).rgb <= 1e-4);
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("an empty scene renders the background", "[rasterizer]") {
  VulkanContext& ctx = test::gpu();
  Camera cam = test::testCamera(20, 20);
  GaussianModel m;
  m.resize(0);
  GaussianDeviceArrays params(ctx, "p.");
  params.upload(m);
  SplatRasterizer r(ctx, 0);
  r.forward(cam, params, 0, 0, glm::vec3(0.25f, 0.5f, 0.75f));
  auto rgbt = r.readRgbT();
  for (size_t p = 0; p < 400; ++p) {
    REQUIRE(rgbt[p * 4] == Approx(0.25f));
    REQUIRE(rgbt[p * 4 + 3] == 1.0f);
  }
}

TEST_CASE("device memory bookkeeping follows buffer allocations and frees", "[engine]") {
  VulkanContext& ctx = test::gpu();
  const uint64_t before = ctx.allocatedBytes();
  ctx.resetPeakAllocation();
  {
    GpuBuffer a(ctx, "test.a"), b(ctx, "test.b");
    a.reserve(1 << 20);
    b.reserve(3 << 20);
    CHECK(ctx.allocatedBytes() >= before + (4u << 20));
    a.reserve(2 << 20);  // grows: the old allocation is freed
    CHECK(ctx.allocatedBytes() >= before + (5u << 20));
    CHECK(ctx.allocatedBytes() < before + (7u << 20));
  }
  CHECK(ctx.allocatedBytes() == before);
  CHECK(ctx.peakAllocatedBytes() >= before + (5u << 20));
}

TEST_CASE("repeated training steps keep host memory bounded", "[engine]") {
  // lavapipe 22.3 leaked ~1 MB per step with a uniform-buffer descriptor (docs/perf.md): 400 forward + backward
  // passes over a small scene must not grow the resident set by more than a few MB.
  VulkanContext& ctx = test::gpu();
  Camera cam = test::testCamera(64, 48);
  GaussianModel m = test::randomScene(500, 0, 5);
  GaussianDeviceArrays params(ctx, "p."), grads(ctx, "g.");
  params.upload(m);
  SplatRasterizer r(ctx, 0);
  PixelGrads pg;
  pg.rgba.assign(size_t(cam.width) * cam.height * 4, 1e-3f);
  auto residentKiB = [] {
    std::ifstream f("/proc/self/statm");
    size_t pages = 0, resident = 0;
    f >> pages >> resident;
    return resident * size_t(sysconf(_SC_PAGESIZE)) / 1024;
  };
  auto step = [&] {
    r.forward(cam, params, m.count, 3, glm::vec3(0.5f));
    r.backward(params, pg, grads);
  };
  for (int i = 0; i < 50; ++i) step();  // warm-up: kernels built, buffers at size
  const size_t before = residentKiB();
  for (int i = 0; i < 400; ++i) step();
  const size_t after = residentKiB();
  INFO("resident set " << before << " KiB -> " << after << " KiB over 400 steps");
  CHECK(after < before + 16 * 1024);
  CHECK(ctx.validationMessages() == 0);
}

namespace {
// The parameter gradients two rasterizers' last backward passes left in their arrays are the same bits.
void checkSameParameterGrads(const SplatRasterizer& ra, const GaussianDeviceArrays& ga, const SplatRasterizer& rb,
                             const GaussianDeviceArrays& gb, const GaussianModel& m) {
  GaussianModel a = m, b = m;
  ra.downloadGrads(ga, m, a);
  rb.downloadGrads(gb, m, b);
  for (int g = 0; g < kParamGroups; ++g) {
    INFO("group " << paramGroupName(ParamGroup(g)));
    CHECK(a.data[g] == b.data[g]);
  }
}
}  // namespace

TEST_CASE("a view that culls most Gaussians: the visible ones' gradients as without the culled, zeros for these", "[rasterizer]") {
  // Where at most half are visible, scan, emit, accumulate and ProjectBwd run over the visible ones (the first of
  // the depth order) and the others' gradients are zero-filled; a room's view sees ~10% of its Gaussians.
  VulkanContext& ctx = test::gpu();
  const Camera cam = test::testCamera(64, 48);
  const glm::vec3 eye = cam.center();
  for (RasterKernels kernels : {RasterKernels::Tile, RasterKernels::Auto})
    for (uint32_t C : {0u, 8u})
      for (CandidateCull cull : {CandidateCull::Off, CandidateCull::On}) {
        INFO("kernels " << (kernels == RasterKernels::Tile ? "tile" : "auto") << ", C = " << C << ", culling first "
                        << (cull == CandidateCull::On));
        const GaussianModel seen = test::randomScene(600, C, 23 + C);
        // The same Gaussians followed by 3 x as many mirrored through the camera center: behind it, all culled.
        GaussianModel all = seen;
        all.resize(seen.count * 4);
        for (size_t i = seen.count; i < all.count; ++i) {
          const size_t j = i % seen.count;
          for (int g = 0; g < kParamGroups; ++g) {
            const size_t w = all.width(ParamGroup(g));
            std::copy_n(seen.data[g].begin() + long(j * w), w, all.data[g].begin() + long(i * w));
          }
          for (int a = 0; a < 3; ++a) {
            float& x = all.group(ParamGroup::Means)[3 * i + a];
            x = 2.0f * eye[a] - x;
          }
        }
        GaussianDeviceArrays pSeen(ctx, "ps."), pAll(ctx, "pa."), gSeen(ctx, "gs."), gAll(ctx, "ga.");
        pSeen.upload(seen);
        pAll.upload(all);
        RasterOptions cullOptions;
        cullOptions.candidateCull = cull;
        RasterOptions fullPath;  // the reference: every Gaussian projected, ProjectBwd over all
        fullPath.candidateCull = CandidateCull::Off;
        SplatRasterizer rSeen(ctx, C, kernels, true, fullPath), rAll(ctx, C, kernels, true, cullOptions);
        const PixelGrads pg = test::randomPixelGrads(size_t(cam.width) * cam.height, C, 31, 0.1f);
        // First a step turned around (the mirrored ones in view, with gradients), so that stale values would show.
        Camera back = cam;
        back.viewmat =
            glm::mat4(glm::vec4(-1, 0, 0, 0), glm::vec4(0, 1, 0, 0), glm::vec4(0, 0, -1, 0), glm::vec4(0, 0, 0, 1)) * cam.viewmat;
        rAll.forward(back, pAll, all.count, 3, glm::vec3(0.3f));
        rAll.backward(pAll, pg, gAll);
        rSeen.forward(cam, pSeen, seen.count, 3, glm::vec3(0.3f));
        rAll.forward(cam, pAll, all.count, 3, glm::vec3(0.3f));
        REQUIRE(rAll.visibleCount() == rSeen.visibleCount());
        REQUIRE(2 * rSeen.visibleCount() > seen.count);  // the direct ProjectBwd here (not culling first)
        REQUIRE(!rSeen.culledFirst());
        REQUIRE(2 * rAll.visibleCount() <= all.count);  // over the visible only there
        REQUIRE(rAll.culledFirst() == (cull == CandidateCull::On));
        if (cull == CandidateCull::On) {  // those behind the camera not projected
          CHECK(rAll.candidateCount() <= seen.count);
        }
        {
          const auto ta = rAll.readTileCounts(), ts = rSeen.readTileCounts();
          CHECK(std::equal(ts.begin(), ts.end(), ta.begin()));
          CHECK(std::all_of(ta.begin() + long(ts.size()), ta.end(), [](uint32_t c) { return c == 0u; }));
        }
        CHECK(rAll.readRgbT() == rSeen.readRgbT());
        rSeen.backward(pSeen, pg, gSeen);
        rAll.backward(pAll, pg, gAll);
        GaussianModel a = seen, b = all;
        rSeen.downloadGrads(gSeen, seen, a);
        rAll.downloadGrads(gAll, all, b);
        for (int g = 0; g < kParamGroups; ++g) {
          INFO("group " << paramGroupName(ParamGroup(g)));
          const size_t w = seen.width(ParamGroup(g)), head = seen.count * w;
          REQUIRE(b.data[g].size() == all.count * w);
          CHECK(std::equal(a.data[g].begin(), a.data[g].end(), b.data[g].begin()));
          CHECK(std::all_of(b.data[g].begin() + long(head), b.data[g].end(), [](float v) { return v == 0.0f; }));
          size_t nonZero = 0;
          for (float v : a.data[g]) nonZero += v != 0.0f;
          if (w > 0 && !(ParamGroup(g) == ParamGroup::Features && C == 0)) CHECK(nonZero > 0);
        }
        for (bool absolute : {false, true}) {  // what densification reads: the same Gaussians and values either way
          std::vector<uint32_t> idSeen, idAll;
          std::vector<glm::vec2> mSeen, mAll;
          rSeen.readMean2dGrads(absolute, idSeen, mSeen);
          rAll.readMean2dGrads(absolute, idAll, mAll);
          CHECK(idSeen.size() <= rSeen.visibleCount());
          CHECK(idAll == idSeen);
          CHECK(mAll == mSeen);
        }
        const auto rs = rSeen.readGrad2d(), ra = rAll.readGrad2d();
        CHECK(std::equal(rs.begin(), rs.end(), ra.begin()));
        CHECK(std::all_of(ra.begin() + long(rs.size()), ra.end(), [](float v) { return v == 0.0f; }));
      }
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("feature regions: features only where asked, everything else as a render without them", "[rasterizer]") {
  // The fits render the field's channels only in the regions their pixel pairs are drawn from. Inside the regions
  // the features and every gradient must be those of the full render (with the feature gradients outside set to
  // zero); colors, depth and counts everywhere; the features outside are 0.
  VulkanContext& ctx = test::gpu();
  if (!SplatRasterizer::subgroupKernelsSupported(ctx)) {
    WARN("skipped: the device cannot run the subgroup kernels (regions render the features everywhere there)");
    return;
  }
  const Camera cam = test::testCamera(72, 56);  // a 5 x 4 region grid, the last row and column partial
  for (uint32_t C : {8u, 5u})
    for (uint32_t tile : {8u, 16u})
      for (bool toGeometry : {false, true}) {
        INFO("C = " << C << ", binning " << tile << ", features to geometry " << toGeometry);
        RasterOptions binning;
        binning.tileSize = tile;
        GaussianModel m = test::randomScene(2000, C, 17 + C);
        GaussianDeviceArrays params(ctx, "p."), gFull(ctx, "gf."), gReg(ctx, "gr.");
        params.upload(m);
        const glm::uvec2 grid = SplatRasterizer::regionGrid(cam.width, cam.height);
        REQUIRE(grid == glm::uvec2(5, 4));
        std::vector<uint8_t> regions(grid.x * grid.y, 0);
        for (size_t r = 0; r < regions.size(); ++r) regions[r] = (r * 7 + 3) % 5 < 2;  // 8 of 20, edges included
        regions[grid.x * grid.y - 1] = 1;
        const size_t P = size_t(cam.width) * cam.height;
        auto inRegion = [&](size_t p) { return regions[(p / size_t(cam.width)) / 16 * grid.x + (p % size_t(cam.width)) / 16] != 0; };
        PixelGrads pg = test::randomPixelGrads(P, C, 5, 0.1f);
        for (size_t p = 0; p < P; ++p)
          if (!inRegion(p))
            for (uint32_t c = 0; c < C; ++c) pg.features[p * C + c] = 0.0f;

        SplatRasterizer full(ctx, C, RasterKernels::Subgroup, toGeometry, binning),
            reg(ctx, C, RasterKernels::Subgroup, toGeometry, binning);
        full.forward(cam, params, m.count, 3, glm::vec3(0.3f));
        reg.forward(cam, params, m.count, 3, glm::vec3(0.3f), &regions);
        REQUIRE(reg.renderedRegions());
        CHECK(reg.tileSize() == full.tileSize());
        CHECK(reg.tileSize() == tile);
        CHECK(reg.readRgbT() == full.readRgbT());
        CHECK(reg.readDepth() == full.readDepth());
        CHECK(reg.readCounts() == full.readCounts());
        const auto fFull = full.readFeatures(), fReg = reg.readFeatures();
        size_t inside = 0, outsideNonZero = 0, insideDiffer = 0;
        for (size_t p = 0; p < P; ++p)
          for (uint32_t c = 0; c < C; ++c) {
            if (inRegion(p)) {
              ++inside;
              insideDiffer += fReg[p * C + c] != fFull[p * C + c];
            } else {
              outsideNonZero += fReg[p * C + c] != 0.0f;
            }
          }
        CHECK(inside > 0);
        CHECK(insideDiffer == 0);
        CHECK(outsideNonZero == 0);

        full.backward(params, pg, gFull);
        reg.backward(params, pg, gReg);
        CHECK(reg.readGrad2d() == full.readGrad2d());
        checkSameParameterGrads(full, gFull, reg, gReg, m);
        // A mask of the wrong size is refused.
        std::vector<uint8_t> wrong(3, 1);
        CHECK_THROWS_WITH(reg.forward(cam, params, m.count, 3, glm::vec3(0.3f), &wrong), Catch::Contains("feature regions"));
      }
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("a tile with tens of thousands of faint Gaussians renders as the CPU reference, or the loop guard says why not", "[rasterizer]") {
  // llvmpipe ends an invocation's loops after 65535 iterations in all (docs/loop_bounds.md): a pixel walking a long
  // tile list must stay under it, and a kernel that does not sets its loop-status word (the render throws). Small
  // faint Gaussians (about a pixel, opacity 0.01) spread over a 16x16 image (one tile): a pixel is touched by a few
  // hundred of them, nothing saturates, so every pixel walks the whole list. The tile kernels (the GPU path; a CPU
  // device runs the subgroup ones) take one iteration or more per entry: on llvmpipe the forward fits 50000 entries and
  // not 70000, their backward (more per entry) fits neither; the subgroup kernels fit all.
  VulkanContext& ctx = test::gpu();
  const bool llvmpipe = ctx.deviceName().find("llvmpipe") != std::string::npos;
  Camera cam = test::testCamera(16, 16);
  const glm::mat4 c2w = glm::inverse(cam.viewmat);
  for (size_t n : {size_t(8000), size_t(50000), size_t(70000)}) {
    for (uint32_t C : {0u, 16u}) {
      GaussianModel m = test::randomScene(n, C, 91, test::SceneKind::Mixed);
      std::mt19937 rng(5);
      std::uniform_real_distribution<float> u(-1.0f, 1.0f);
      for (size_t i = 0; i < n; ++i) {
        const glm::vec3 pw(c2w * glm::vec4(1.8f * u(rng), 1.8f * u(rng), 3.0f + 0.5f * u(rng), 1.0f));  // distinct depths: one order
        for (int a = 0; a < 3; ++a) m.group(ParamGroup::Means)[3 * i + a] = pw[a], m.group(ParamGroup::LogScales)[3 * i + a] = -1.9f;
        m.group(ParamGroup::OpacityLogits)[i] = -4.6f;  // 0.01: a pixel sees a few hundred, T does not saturate
      }
      std::vector<RasterKernels> kernels{RasterKernels::Tile};
      if (SplatRasterizer::subgroupKernelsSupported(ctx)) kernels.push_back(RasterKernels::Subgroup);
      for (RasterKernels k : kernels) {
        const bool tile = k == RasterKernels::Tile;
        INFO((tile ? "tile" : "subgroup") << " kernels, n=" << n << " C=" << C);
        if (tile && llvmpipe && n > 50000) {
          CHECK_THROWS_WITH(compareForward(ctx, m, cam, 1, k), Catch::Contains("65535") && Catch::Contains("forward"));
          continue;
        }
        Diff d = compareForward(ctx, m, cam, 1, k);
        INFO("coverage=" << d.coverage << " max diff rgb=" << d.rgb << " alpha=" << d.alpha << " feat=" << d.feat);
        CHECK(d.coverage > 0.05);
        CHECK(d.rgb <= 1e-3);
        CHECK(d.alpha <= 1e-4);
        CHECK(d.feat <= 1e-3);
        GaussianDeviceArrays params(ctx, "faint."), grads(ctx, "faint.g.");
        params.upload(m);
        SplatRasterizer r(ctx, C, k);
        r.forward(cam, params, m.count, 1, glm::vec3(0.2f));
        PixelGrads pg;
        pg.rgba.assign(size_t(cam.width) * cam.height * 4, 0.01f);
        if (tile && llvmpipe && n > 8000)
          CHECK_THROWS_WITH(r.backward(params, pg, grads), Catch::Contains("65535") && Catch::Contains("backward"));
        else CHECK_NOTHROW(r.backward(params, pg, grads));
      }
    }
  }
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("absgrad: the record's |mean2d| entries are the sum over pixels of each pixel's |dL/dmean2d|, the rest unchanged",
          "[rasterizer][slow]") {
  // The backward is linear in the pixel gradients and a pixel's term depends on its own gradient only: the term of
  // pixel p is the mean2d gradient of a backward whose pixel gradients are zero but at p.
  VulkanContext& ctx = test::gpu();
  const Camera cam = test::testCamera(24, 20);
  const size_t P = size_t(cam.width) * cam.height;
  std::vector<RasterKernels> kernels{RasterKernels::Tile};
  if (SplatRasterizer::subgroupKernelsSupported(ctx)) kernels.push_back(RasterKernels::Subgroup);
  for (RasterKernels kernel : kernels)
    for (uint32_t C : {0u, 4u})
      for (uint32_t tile : {8u, 16u}) {
        INFO((kernel == RasterKernels::Tile ? "tile" : "subgroup") << " kernels, C = " << C << ", binning " << tile);
        RasterOptions plainOptions, absOptions;
        plainOptions.tileSize = absOptions.tileSize = tile;
        absOptions.absMean2dGrad = true;
        GaussianModel m = test::randomScene(60, C, 23 + C);
        GaussianDeviceArrays params(ctx, "p."), gPlain(ctx, "gp."), gAbs(ctx, "ga.");
        params.upload(m);
        const PixelGrads pg = test::randomPixelGrads(P, C, 9, 0.1f);
        SplatRasterizer plain(ctx, C, kernel, true, plainOptions), withAbs(ctx, C, kernel, true, absOptions);
        plain.forward(cam, params, m.count, 3, glm::vec3(0.3f));
        withAbs.forward(cam, params, m.count, 3, glm::vec3(0.3f));
        plain.backward(params, pg, gPlain);
        withAbs.backward(params, pg, gAbs);
        const size_t V = gpu::gradStride(C);
        const auto rp = plain.readGrad2d(), ra = withAbs.readGrad2d();
        REQUIRE(rp.size() == m.count * V);
        REQUIRE(ra.size() == rp.size());
        size_t differ = 0, plainAbsNonZero = 0;
        for (size_t i = 0; i < m.count; ++i)
          for (size_t k = 0; k < gpu::GRAD2D_BASE + C; ++k) {
            if (k == gpu::GRAD2D_ABS_MEAN2D || k == gpu::GRAD2D_ABS_MEAN2D + 1) plainAbsNonZero += rp[i * V + k] != 0.0f;
            else differ += rp[i * V + k] != ra[i * V + k];
          }
        CHECK(differ == 0);
        CHECK(plainAbsNonZero == 0);
        checkSameParameterGrads(plain, gPlain, withAbs, gAbs, m);
        // The sum of each pixel's magnitude, one backward per pixel.
        std::vector<double> expect(m.count * 2, 0.0);
        const auto tileCounts = plain.readTileCounts();
        PixelGrads one;
        one.rgba.assign(P * 4, 0.0f);
        one.depth.assign(P, 0.0f);
        one.features.assign(P * C, 0.0f);
        for (size_t p = 0; p < P; ++p) {
          for (int k = 0; k < 4; ++k) one.rgba[p * 4 + k] = pg.rgba[p * 4 + k];
          one.depth[p] = pg.depth[p];
          for (uint32_t c = 0; c < C; ++c) one.features[p * C + c] = pg.features[p * C + c];
          plain.backward(params, one, gPlain);
          const auto r = plain.readGrad2d();
          for (size_t i = 0; i < m.count; ++i)
            for (int k = 0; k < 2; ++k) expect[2 * i + k] += std::abs(double(r[i * V + k]));
          for (int k = 0; k < 4; ++k) one.rgba[p * 4 + k] = 0.0f;
          one.depth[p] = 0.0f;
          for (uint32_t c = 0; c < C; ++c) one.features[p * C + c] = 0.0f;
        }
        size_t visible = 0, bad = 0;
        for (size_t i = 0; i < m.count; ++i) {
          if (!tileCounts[i]) continue;
          ++visible;
          for (int k = 0; k < 2; ++k) {
            const double got = ra[i * V + gpu::GRAD2D_ABS_MEAN2D + k], want = expect[2 * i + k];
            // Not below the magnitude of the signed sum (the triangle inequality), equal to the sum of magnitudes.
            if (got + 1e-6 < std::abs(double(ra[i * V + k])) || std::abs(got - want) > 1e-4 * want + 1e-7) {
              ++bad;
              UNSCOPED_INFO("Gaussian " << i << " axis " << k << ": " << got << ", expected " << want);
            }
          }
        }
        CHECK(visible > 20);
        CHECK(bad == 0);
      }
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE(
    "many channels on a fitted scene: the subgroup kernels render the tile kernels' features, both backwards agree, the same bits twice",
    "[rasterizer][slow]") {
  // Random scenes did not show it: on fitted scenes the kernels at 40-64 channels stopped short on llvmpipe, the
  // channel loops not unrolled there counting against its 65535-iteration loop budget (docs/loop_bounds.md): the
  // subgroup forward with 2-4 rows per invocation lost the features of some pixels (the conditioned field design
  // renders 4 x 16 channels), the tile backward whole splats. Now those loops are unrolled. A short fit of the
  // default scene, then 48 channels through both kernel families, at one row per invocation and at 4.
  VulkanContext& ctx = test::gpu();
  if (!SplatRasterizer::subgroupKernelsSupported(ctx)) {
    WARN("skipped: no subgroup kernels on this device");
    return;
  }
  const std::filesystem::path dir = test::freshTempDir("raster_fitted");
  SceneDatasetOptions so;
  so.views = 16;
  so.width = so.height = 128;
  writeSceneDataset(ctx, loadGltfScene(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/living_room.gltf"), so, dir.string());
  Dataset ds = loadDataset(dir.string(), DatasetOptions{});
  FitOptions fo;
  fo.steps = 700;
  fo.checkpointEvery = 0;
  fo.logEvery = 1000000;
  Trainer t(ctx, ds, fo, (dir / "run").string());
  t.run();
  const uint32_t C = 48;
  GaussianModel m = t.model();
  m.featureChannels = C;
  m.group(ParamGroup::Features).resize(m.count * C);
  for (size_t i = 0; i < m.group(ParamGroup::Features).size(); ++i) m.group(ParamGroup::Features)[i] = 0.5f + 0.01f * float(i % 53);
  GaussianDeviceArrays params(ctx, "fitted.");
  params.upload(m);
  auto render = [&](RasterKernels k, uint32_t rows, const Camera& cam, std::vector<float>& grads) {
    RasterOptions ro;
    ro.forwardRows = ro.backwardRows = rows;
    SplatRasterizer r(ctx, C, k, false, ro);
    r.forward(cam, params, m.count, fo.shDegree, glm::vec3(1.0f));
    PixelGrads pg;
    pg.rgba.assign(size_t(cam.width) * cam.height * 4, 0.0f);
    pg.features.resize(size_t(cam.width) * cam.height * C);
    for (size_t i = 0; i < pg.features.size(); ++i) pg.features[i] = 0.01f * float(int(i % 13) - 6);
    GaussianDeviceArrays g(ctx, "fitted.g.");
    r.backward(params, pg, g);
    grads = g[ParamGroup::Features].downloadVector<float>(m.count * C);
    return r.readFeatures();
  };
  size_t badRows4 = 0, tileGradsOff = 0;
  for (size_t v = 0; v < 3; ++v) {
    const Camera& cam = ds.train[v].camera;
    std::vector<float> gTile, gSub, gSubAgain, gSub4;
    const std::vector<float> tile = render(RasterKernels::Tile, 0, cam, gTile), sub = render(RasterKernels::Subgroup, 0, cam, gSub),
                             sub4 = render(RasterKernels::Subgroup, 4, cam, gSub4);
    render(RasterKernels::Subgroup, 0, cam, gSubAgain);  // in the memory the others left
    size_t bad = 0;
    for (size_t i = 0; i < tile.size(); ++i) bad += !(std::abs(tile[i] - sub[i]) <= 1e-4f * (1.0f + std::abs(tile[i])));
    for (size_t i = 0; i < tile.size(); ++i) badRows4 += !(std::abs(tile[i] - sub4[i]) <= 1e-4f * (1.0f + std::abs(tile[i])));
    for (size_t i = 0; i < gTile.size(); ++i) tileGradsOff += !(std::abs(gTile[i] - gSub[i]) <= 1e-3f * (1.0f + std::abs(gTile[i])));
    INFO("view " << v << ": " << bad << " of " << tile.size() << " feature values differ");
    CHECK(bad == 0);
    CHECK(gSub == gSubAgain);
  }
  INFO("tile-kernel backward: " << tileGradsOff << " feature gradients away from the subgroup kernels' over 3 views; 4 rows: " << badRows4
                                << " feature values away from the tile kernels'");
  CHECK(tileGradsOff == 0);
  CHECK(badRows4 == 0);
  CHECK(ctx.validationMessages() == 0);
  std::filesystem::remove_all(dir);
}

TEST_CASE("Adam on the SH gradient's rows: the same bits as on the expanded gradient", "[rasterizer][optim]") {
  // The trainer keeps the SH gradient as dL/d(rgb) and view directions and Adam expands each Gaussian's 48 values
  // where it uses them; the means move in the same step, so a row expanded from the moved means would differ.
  VulkanContext& ctx = test::gpu();
  // 20000 Gaussians: both halves of downloadGrads' and Adam's two-thread splits run.
  const GaussianModel m0 = test::randomScene(20000, 4, 41);
  const Camera cam = test::testCamera();
  GaussianDeviceArrays params(ctx, "p."), grads(ctx, "g.");
  SplatRasterizer r(ctx, 4, RasterKernels::Auto, true);
  GaussianModel full = m0, rows = m0;
  AdamOptimizer adamFull(LearningRates{}, 1.0, 10), adamRows(LearningRates{}, 1.0, 10);
  for (int step = 0; step < 3; ++step) {
    params.upload(full);
    r.forward(cam, params, full.count, 3, glm::vec3(0.3f));
    PixelGrads pg;
    const size_t P = size_t(cam.width) * cam.height;
    pg.rgba.assign(P * 4, 0.0f);
    for (size_t p = 0; p < P; ++p)
      for (int k = 0; k < 3; ++k) pg.rgba[p * 4 + k] = float((p * 7 + size_t(k) * 3) % 11) / 11.0f - 0.45f;
    r.backward(params, pg, grads);
    GaussianModel gFull = full, gRows = full;
    std::vector<float>().swap(gRows.group(ParamGroup::ShCoeffs));
    ShGradientRows sh;
    r.downloadGrads(grads, full, gFull);
    r.downloadGrads(grads, rows, gRows, sh);
    REQUIRE(sh.count() == full.count);
    float row[48];
    sh.row(7, row);
    CHECK(std::vector<float>(row, row + 48) ==
          std::vector<float>(gFull.group(ParamGroup::ShCoeffs).begin() + 7 * 48, gFull.group(ParamGroup::ShCoeffs).begin() + 8 * 48));
    adamFull.step(full, gFull, step);
    adamRows.step(rows, gRows, step, 0, &sh);
    for (int g = 0; g < kParamGroups; ++g) {
      INFO("step " << step << ", group " << paramGroupName(ParamGroup(g)));
      CHECK(rows.data[g] == full.data[g]);
      CHECK(adamRows.moments()[g][0] == adamFull.moments()[g][0]);
      CHECK(adamRows.moments()[g][1] == adamFull.moments()[g][1]);
    }
  }
  CHECK(full.group(ParamGroup::Means) != m0.group(ParamGroup::Means));  // the means did move
  GaussianModel wrong = m0;
  std::vector<float>().swap(wrong.group(ParamGroup::ShCoeffs));
  ShGradientRows none;
  const GaussianModel before = rows;
  CHECK_THROWS_WITH(adamRows.step(rows, wrong, 3, 0, &none), Catch::Contains("SH gradient rows"));
  CHECK_THROWS_WITH(adamRows.step(rows, wrong, 3), Catch::Contains("the sh gradients are of another model"));
  for (int g = 0; g < kParamGroups; ++g) CHECK(rows.data[g] == before.data[g]);  // a refused step moves nothing
  CHECK(ctx.validationMessages() == 0);
}

TEST_CASE("backward without a depth gradient: the same bits as with a zero one", "[rasterizer]") {
  // The subgroup backward skips the depth term's cross-lane sum where no depth gradient is given (every training
  // step); the slots must be those of the kernel that sums the zeros: with and without channels, with feature
  // regions (their own kernels) and on the one-block fallback (16x16 binning, one slot per entry).
  VulkanContext& ctx = test::gpu();
  struct Case {
    uint32_t C;
    bool regions, oneBlock;
  };
  for (const Case c : {Case{0, false, false}, Case{8, false, false}, Case{8, true, false}, Case{0, false, true}}) {
    const uint32_t C = c.C;
    INFO("channels " << C << (c.regions ? ", regions" : "") << (c.oneBlock ? ", one block" : ""));
    const GaussianModel m = test::randomScene(400, C, 52 + C);
    const Camera cam = test::testCamera();
    GaussianDeviceArrays params(ctx, "p."), ga(ctx, "ga."), gb(ctx, "gb.");
    params.upload(m);
    RasterOptions options;
    if (c.oneBlock) options.tileSize = 16, options.oneBlockBackward = true;
    SplatRasterizer r(ctx, C, RasterKernels::Auto, true, options);
    const glm::uvec2 grid = SplatRasterizer::regionGrid(cam.width, cam.height);
    std::vector<uint8_t> regions(size_t(grid.x) * grid.y, 0);
    for (size_t i = 0; i < regions.size(); i += 2) regions[i] = 1;
    r.forward(cam, params, m.count, 3, glm::vec3(0.2f), c.regions ? &regions : nullptr);
    if (c.regions) CHECK(r.renderedRegions() == SplatRasterizer::subgroupKernelsSupported(ctx));
    const size_t P = size_t(cam.width) * cam.height;
    PixelGrads pg;
    pg.rgba.resize(P * 4);
    for (size_t i = 0; i < pg.rgba.size(); ++i) pg.rgba[i] = float((i * 13) % 17) / 17.0f - 0.5f;
    pg.features.assign(P * C, 0.25f);
    r.backward(params, pg, ga);
    GaussianModel a = m, b = m;
    r.downloadGrads(ga, m, a);
    pg.depth.assign(P, 0.0f);
    r.backward(params, pg, gb);
    r.downloadGrads(gb, m, b);
    for (int g = 0; g < kParamGroups; ++g) {
      INFO("group " << paramGroupName(ParamGroup(g)));
      CHECK(a.data[g] == b.data[g]);
    }
    pg.depth.assign(P, 0.5f);  // and a real depth gradient moves the means
    r.backward(params, pg, gb);
    r.downloadGrads(gb, m, b);
    CHECK(a.group(ParamGroup::Means) != b.group(ParamGroup::Means));
  }
  CHECK(ctx.validationMessages() == 0);
}
