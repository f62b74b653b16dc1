#include "tools/bench_command.h"

#include <algorithm>
#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#endif
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <random>
#include <sstream>
#include <thread>
#include <filesystem>

#include "engine/io/dataset.h"
#include "engine/io/ply_io.h"
#include "engine/optim/adam.h"
#include "engine/optim/image_loss.h"
#include "engine/raster/raster_kernels.h"
#include "engine/raster/splat_rasterizer.h"
#include "engine/train/trainer.h"
#include "engine/vulkan/command_sequence.h"
#include "engine/vulkan/compute_kernel.h"
#include "fields/field_query.h"
#include "fields/graph/graph_eval.h"
#include "fields/graph/scene_graph_builder.h"
#include "fields/graph/segmentation.h"
#include "fields/relation_field.h"
#include "tools/cli_args.h"
#include "tools/environment.h"
#include "tools/graph_commands.h"
#include "tools/run_files.h"

namespace splatrel {

namespace {
using clk = std::chrono::steady_clock;
double ms(clk::time_point a, clk::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

// A scene like a fitted object: N Gaussians in a ball of radius 1 seen from distance 3, sizes shrinking with N.
GaussianModel benchScene(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  std::normal_distribution<float> nd(0, 1);
  GaussianModel m;
  m.resize(n);
  const float s = std::log(0.9f * std::cbrt(4.19f / float(n)));
  for (size_t i = 0; i < n; ++i) {
    glm::vec3 p;
    do p = glm::vec3(u(rng), u(rng), u(rng)) * 2.0f - 1.0f;
    while (glm::dot(p, p) > 1);
    for (int k = 0; k < 3; ++k) {
      m.group(ParamGroup::Means)[3 * i + k] = p[k];
      m.group(ParamGroup::LogScales)[3 * i + k] = s + 0.5f * nd(rng);
      m.group(ParamGroup::ShCoeffs)[i * 48 + k] = nd(rng);
    }
    for (int k = 0; k < 4; ++k) m.group(ParamGroup::Quats)[4 * i + k] = nd(rng);
    m.group(ParamGroup::OpacityLogits)[i] = nd(rng);
  }
  return m;
}

Camera benchCamera(int size) {
  Camera c;
  c.width = c.height = size;
  c.fx = c.fy = 1.1f * size;
  c.cx = c.cy = 0.5f * size;
  c.viewmat = glm::mat4(1.0f);
  c.viewmat[3] = glm::vec4(0, 0, 3.0f, 1);
  c.name = "bench";
  return c;
}
// Nominal FLOP per evaluated Gaussian-pixel pair, counted from the kernels' arithmetic (exp counted as 1).
constexpr double kFwdFlopPerPair = 25.0;
constexpr double kBwdFlopPerPair = 70.0;

// Multiply-add peak in GFLOP/s measured with the FmaPeak kernel, best of 3: from its timestamps, and from the host's
// wall clock around the submission (a cross-check of the timestamps: a CPU driver's could bracket less than the work).
struct FmaPeak {
  double timestamps = 0, wallClock = 0;
};
FmaPeak measureFmaPeak(VulkanContext& ctx) {
  ComputeKernel k(ctx, raster_kernels::fmaPeak());
  GpuBuffer out(ctx, "fma_out");
  const uint32_t groups = 512, iters = 1024, chains = 32;
  out.reserve(size_t(groups) * 256 * 4);
  CommandSequence seq(ctx);
  const double flop = double(groups) * 256 * iters * chains * 2;
  FmaPeak best;
  for (int r = 0; r < 3; ++r) {
    const gpu::FmaArgs a{iters};
    seq.begin();
    seq.dispatch(Bindings(k).set(gpu::FMA_PEAK_OUT, out), a, groups);
    seq.mark("fma");
    const auto t0 = std::chrono::steady_clock::now();
    seq.submit();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double msv = seq.stageTimes().empty() ? 0 : seq.stageTimes()[0].second;
    if (msv > 0) best.timestamps = std::max(best.timestamps, flop / (msv * 1e6));
    if (wall > 0) best.wallClock = std::max(best.wallClock, flop / wall / 1e9);
  }
  return best;
}

// The same on the host, natively: every hardware thread runs independent fused multiply-add chains (12 x 8 lanes
// with AVX2 + FMA, else scalar std::fma); best of 3, GFLOP/s. A cross-check of the device figure on a CPU driver,
// where the device is these cores.
double measureNativeFmaPeak() {
  const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
  const long iters = 4000000;
  double best = 0;
  for (int r = 0; r < 3; ++r) {
    std::vector<float> sink(threads);
    auto work = [&](unsigned t) {
#if defined(__AVX2__) && defined(__FMA__)
      // 12 chains in registers (with b and c, 14 of the 16 ymm): more than latency x FMA ports on current x86 cores.
      __m256 a[12];
      for (int j = 0; j < 12; ++j) a[j] = _mm256_set1_ps(1e-7f * float(t) + 0.01f * float(j));
      const __m256 b = _mm256_set1_ps(0.999f), c = _mm256_set1_ps(0.001f);
      for (long i = 0; i < iters; ++i) {
#pragma GCC unroll 12
        for (int j = 0; j < 12; ++j) a[j] = _mm256_fmadd_ps(a[j], b, c);
      }
      float out[8];
      __m256 sum = a[0];
      for (int j = 1; j < 12; ++j) sum = _mm256_add_ps(sum, a[j]);
      _mm256_storeu_ps(out, sum);
      sink[t] = out[0] + out[7];
#else
      float a[16];
      for (int j = 0; j < 16; ++j) a[j] = 1e-7f * float(t) + 0.01f * float(j);
      for (long i = 0; i < iters / 4; ++i)
        for (int j = 0; j < 16; ++j) a[j] = std::fma(a[j], 0.999f, 0.001f);
      sink[t] = a[0] + a[15];
#endif
    };
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t) pool.emplace_back(work, t);
    for (auto& th : pool) th.join();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
#if defined(__AVX2__) && defined(__FMA__)
    const double flop = double(threads) * double(iters) * 12 * 8 * 2;
#else
    const double flop = double(threads) * double(iters / 4) * 16 * 2;
#endif
    if (s > 0 && sink[0] != 12345.0f) best = std::max(best, flop / s / 1e9);
  }
  return best;
}

// Memory bandwidth in GB/s (bytes read + bytes written), best of 3 after a warm-up, on 128-256 MiB (more than the
// host's last-level cache, which would flatter smaller arrays: docs/perf.md): the StreamCopy kernel
// between two device buffers, from its timestamps and from the wall clock around the submission; and on the host's
// threads, a memcpy and an in-place update (x = 0.999 x + 0.001, each line read and written back, as Adam's arrays
// are), the cross-check on a CPU driver, where device memory is host memory.
struct Bandwidth {
  double timestamps = 0, wallClock = 0, hostCopy = 0, hostInPlace = 0;
};
Bandwidth measureBandwidth(VulkanContext& ctx) {
  // The device's buffers as large as one binding may be (lavapipe: 128 MiB), up to the host's 256 MiB and to one
  // vec4 per invocation of a one-dimensional grid (65535 groups of 256 on most GPUs: just under 256 MiB).
  const auto& lim = ctx.properties().limits;
  const size_t limit = std::min({size_t(256) << 20, size_t(lim.maxStorageBufferRange), size_t(lim.maxComputeWorkGroupCount[0]) * 256 * 16});
  const size_t bytes = limit / 16 * 16, vec4s = bytes / 16;
  ComputeKernel k(ctx, raster_kernels::streamCopy());
  GpuBuffer src(ctx, "stream_src"), dst(ctx, "stream_dst");
  src.uploadVector(std::vector<float>(bytes / 4, 1.0f));
  dst.reserve(bytes);
  CommandSequence seq(ctx);
  const gpu::StreamArgs a{uint32_t(vec4s)};
  const uint32_t groups = uint32_t((vec4s + 255) / 256);
  Bandwidth best;
  for (int r = 0; r < 4; ++r) {  // the first one warms up
    seq.begin();
    seq.dispatch(Bindings(k).set(gpu::STREAM_COPY_SRC, src).set(gpu::STREAM_COPY_DST, dst), a, groups);
    seq.mark("copy");
    const auto t0 = std::chrono::steady_clock::now();
    seq.submit();
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double msv = seq.stageTimes().empty() ? 0 : seq.stageTimes()[0].second;
    if (r == 0) continue;
    if (msv > 0) best.timestamps = std::max(best.timestamps, 2.0 * double(bytes) / (msv * 1e6));
    if (wall > 0) best.wallClock = std::max(best.wallClock, 2.0 * double(bytes) / wall / 1e9);
  }
  const unsigned threads = std::max(1u, std::thread::hardware_concurrency());
  const size_t hostBytes = size_t(256) << 20, n = hostBytes / 4;
  std::vector<float> from(n, 1.0f), to(n, 0.0f);
  auto parallel = [&](auto&& work) {  // work(begin, end) over the threads' shares of [0, n); seconds
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<std::thread> pool;
    for (unsigned t = 0; t < threads; ++t) pool.emplace_back([&, t] { work(n * t / threads, n * (t + 1) / threads); });
    for (auto& th : pool) th.join();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  for (int r = 0; r < 4; ++r) {
    const double copy = parallel([&](size_t b, size_t e) { std::memcpy(to.data() + b, from.data() + b, (e - b) * 4); });
    const double inPlace = parallel([&](size_t b, size_t e) {
      for (size_t i = b; i < e; ++i) from[i] = 0.999f * from[i] + 0.001f;
    });
    if (r == 0 || to[n / 2] != 1.0f) continue;
    if (copy > 0) best.hostCopy = std::max(best.hostCopy, 2.0 * double(hostBytes) / copy / 1e9);
    if (inPlace > 0) best.hostInPlace = std::max(best.hostInPlace, 2.0 * double(hostBytes) / inPlace / 1e9);
  }
  return best;
}

// What a row's stages are measured against: the multiply-add peak (GFLOP/s) and the memory bandwidth of the device
// and of the host (GB/s).
struct Peaks {
  double flops = 0, deviceBandwidth = 0, hostBandwidth = 0;
};

// One training step at a time on model m seen from cam against target (interleaved RGB); prints one table row of
// the median stage times over `steps` timed steps (after one warm-up), and under it the memory roofline: per stage
// the bytes it moves at least (its dispatches' buffers once through; Adam: 7 floats per parameter, reading the
// parameter, its gradient and both moments and writing three of them) and its time over the time those bytes take
// at a copy's rate on its side and at the memory's ("x1.0": at the bound).
void benchRow(VulkanContext& ctx, GaussianModel m, const Camera& cam, const std::vector<float>& target, int steps, uint32_t C,
              const Peaks& peaks, const std::vector<uint8_t>* featureRegions = nullptr) {
  const double peak = peaks.flops;
  const char* stages[] = {"upload",   "project", "depth_sort",    "scan",       "emit",        "tile_sort",     "rasterize_fwd",
                          "readback", "loss",    "rasterize_bwd", "accumulate", "project_bwd", "grad_readback", "adam"};
  static bool header = false;
  if (!header) {
    header = true;
    std::printf("%8s %5s %9s", "N", "px", "isect");
    for (const char* s : stages) std::printf(" %9s", s);
    std::printf(" %9s %9s %9s %8s %8s %8s %8s\n", "total_ms", "fwd_Mpx/s", "bwd_Mpx/s", "fwd_peak", "bwd_peak", "walk/px", "dev_MiB");
  }
  const size_t n = m.count;
  const int W = cam.width, H = cam.height;
  ctx.resetPeakAllocation();
  m.featureChannels = C;
  m.resize(n);
  SplatRasterizer r(ctx, C, RasterKernels::Auto, true, rasterOptionsFromEnvironment());
  GaussianDeviceArrays dp(ctx, "bench.p."), dg(ctx, "bench.g.");
  GaussianModel grads = m;
  std::vector<float>().swap(grads.group(ParamGroup::ShCoeffs));  // as the trainer: the SH gradient stays in rows
  ShGradientRows shGrads;
  AdamOptimizer adam(LearningRates{}, 1.0, 1000);
  const size_t P = size_t(W) * H;
  std::vector<float> g;  // the loss's gradient and planes, reused every step as the trainer does
  SsimScratch ssimScratch;
  std::map<std::string, std::vector<double>> samples;  // per stage, one value per timed step
  std::map<std::string, double> stageBytes;            // per device stage, of the last step
  for (int it = 0; it <= steps; ++it) {
    std::map<std::string, double> t;
    auto t0 = clk::now();
    dp.upload(m);
    auto t1 = clk::now();
    r.forward(cam, dp, n, 3, glm::vec3(1.0f), featureRegions);
    auto t2 = clk::now();
    for (auto& [k, v] : r.forwardTimes()) t[k] += v;
    stageBytes.clear();
    for (auto& [k, v] : r.forwardBytes()) stageBytes[k] += v;
    std::vector<float> rgb = rgbOfRgbT(r.readRgbT());
    auto t3 = clk::now();
    photometricLoss(rgb, target, W, H, 0.2, &g, &ssimScratch);
    PixelGrads pg;
    pg.rgba.assign(P * 4, 0.0f);
    for (size_t p = 0; p < P; ++p)
      for (int k = 0; k < 3; ++k) pg.rgba[p * 4 + k] = g[p * 3 + k];
    auto t4 = clk::now();
    r.backward(dp, pg, dg);
    auto t5 = clk::now();
    for (auto& [k, v] : r.backwardTimes()) t[k] += v;
    for (auto& [k, v] : r.backwardBytes()) stageBytes[k] += v;
    r.downloadGrads(dg, m, grads, shGrads);
    auto t6 = clk::now();
    adam.step(m, grads, it, 0, &shGrads);
    auto t7 = clk::now();
    t["upload"] = ms(t0, t1);
    t["readback"] = ms(t2, t3);
    t["loss"] = ms(t3, t4);
    t["grad_readback"] = ms(t5, t6);
    t["adam"] = ms(t6, t7);
    t["total"] = ms(t0, t7);
    if (it > 0)
      for (auto& [k, v] : t) samples[k].push_back(v);
  }
  // Median over the timed steps: this machine's timings scatter too much for a mean to mean much.
  std::map<std::string, double> acc;
  for (auto& [k, v] : samples) {
    std::sort(v.begin(), v.end());
    acc[k] = v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
  }
  // Gaussian-pixel pairs evaluated: for each pixel, the entries of its tile's list up to its last contribution
  // whose exact support box holds the pixel centre (the pairs both kernels compute; the others are skipped or
  // rejected by the box test). Counted on the host from the tile lists and per-pixel counts of the last forward.
  double pairs = 0;
  std::vector<uint32_t> counts = r.readCounts();
  {
    auto sp = r.readSplats();
    std::vector<glm::uvec2> ranges;
    std::vector<uint32_t> lists = r.readTileLists(ranges);
    const int ts = int(r.tileSize()), tilesX = (W + ts - 1) / ts;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const glm::uvec2 rg = ranges[size_t(y / ts) * tilesX + x / ts];
        const uint32_t walked = counts[size_t(y) * W + x];
        for (uint32_t i = 0; i < walked && rg.x + i < rg.y; ++i) {
          const gpu::Splat2D& s = sp[lists[rg.x + i]];
          if (std::abs(s.xy_depth_opacity.x - (x + 0.5f)) <= s.conic_radius.w && std::abs(s.xy_depth_opacity.y - (y + 0.5f)) <= s.rgb.w)
            pairs += 1;
        }
      }
  }
  // List entries each pixel walks up to its last contribution (what a per-pixel loop costs at least).
  double walk = 0;
  for (uint32_t c : counts) walk += c;
  std::printf("%8zu %5d %9zu", n, W, r.intersections());
  for (const char* s : stages) std::printf(" %9.2f", acc[s]);
  const double fwdG = pairs * kFwdFlopPerPair / (acc["rasterize_fwd"] * 1e6), bwdG = pairs * kBwdFlopPerPair / (acc["rasterize_bwd"] * 1e6);
  std::printf(" %9.1f %9.1f %9.1f %7.1f%% %7.1f%% %8.1f %8.1f\n", acc["total"], pairs / (acc["rasterize_fwd"] * 1e3),
              pairs / (acc["rasterize_bwd"] * 1e3), 100 * fwdG / peak, 100 * bwdG / peak, walk / double(P),
              double(ctx.peakAllocatedBytes()) / double(1 << 20));
  size_t params = 0;
  for (const auto& g : m.data) params += g.size();
  // Parameter, gradient and both moments read, three written; the SH gradient is read as its rows (6 floats a Gaussian).
  const double shParams = double(m.group(ParamGroup::ShCoeffs).size());
  stageBytes["adam"] = 4.0 * (7.0 * double(params) - shParams + 6.0 * double(n));
  std::printf("%24s", "roofline (MB, x copy / x memory):");
  for (const char* s : stages) {
    auto b = stageBytes.find(s);
    if (b == stageBytes.end()) continue;
    const bool host = std::string(s) == "adam";
    // x copy: the stage's time over its bytes at the rate of a copy on the same side (the device kernel, or the
    // host's threads); x memory: at the memory's (the faster of the two copies).
    const double copy = host ? peaks.hostBandwidth : peaks.deviceBandwidth, memory = std::max(peaks.deviceBandwidth, peaks.hostBandwidth);
    auto over = [&](double gbs) { return gbs > 0 ? acc[s] / (b->second / (gbs * 1e6)) : 0.0; };
    std::printf(" %s %.1f x%.1f/%.1f", s, b->second / 1e6, over(copy), over(memory));
  }
  std::printf("\n");
  // Which paths the step took: the stages after the depth sort work on the visible Gaussians only, and where at
  // most half are visible the sort and ProjectBwd too; where the forward culled first, ProjectFwd and the sort ran
  // over the candidates (the roofline's bytes count the bound buffers whole).
  const size_t visible = r.visibleCount();
  const double pct = n ? 100.0 / double(n) : 0.0;
  std::printf("%24s %zu of %zu (%.1f%%)", "visible Gaussians:", visible, n, pct * double(visible));
  if (r.culledFirst())
    std::printf(": culled first, ProjectFwd and the depth sort over %zu candidates (%.1f%%), ProjectBwd over the visible",
                r.candidateCount(), pct * double(r.candidateCount()));
  else if (r.sortedVisibleOnly()) std::printf(": depth sort and ProjectBwd over those only");
  std::printf("\n");
  std::fflush(stdout);
}
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// The relationship field's costs on a fitted run: the training step without and with the feature channels (the
// rasterizer's stages, on the run's model and first training view), the field losses on the host, a relevancy map
// at 256x256 and per-Gaussian relevancy at the run's size and at >= 100k Gaussians. Medians after one warm-up.
// The model repeated until it holds at least `atLeast` Gaussians (the per-Gaussian costs at a larger count).
GaussianModel tiledModel(const GaussianModel& model, size_t atLeast) {
  GaussianModel tiled = model;
  while (tiled.count < atLeast) {
    GaussianModel next = tiled;
    next.resize(tiled.count * 2);
    for (int g = 0; g < kParamGroups; ++g)
      std::copy(tiled.data[g].begin(), tiled.data[g].end(), next.data[g].begin() + long(tiled.data[g].size()));
    tiled = std::move(next);
  }
  return tiled;
}

// The scene graph as `graph` builds it with its defaults (graphSetup and buildGraph: the training views' masks
// where the data has them, latents lifted from the training renders, the fused edge rule) and what `segment`
// answers for one query, per stage; once per model (each takes seconds). Another model than the run's replaces it
// in the setup (its masks observed again).
void benchSceneGraph(const std::string& run, const std::vector<const GaussianModel*>& models) {
  const GraphCommandOptions defaults;
  for (const GaussianModel* m : models) {
    GraphSetup s = graphSetup(defaults, run);
    // The graph's stages from the masks' observation on (not the run's loading).
    std::erase_if(s.stages, [](const auto& st) { return st.first == "load"; });
    if (m != nullptr && m->count != s.rf.model.count) {
      s.rf.model = *m;
      s.stages.clear();
      s.last = clk::now();
      if (s.masks) {
        observeTrainingMasks(s);
        s.go.masks = s.masks.get();
      }
    }
    s.last = clk::now();
    const PredictedGraph g = buildGraph(s, run);
    double total = 0;
    for (const auto& st : s.stages) total += st.second;
    size_t edges = 0;
    for (const auto& r : g.pairs) edges += r.kept.size();
    std::printf("scene graph, %zu Gaussians (instances from %s, %s edges): %zu instances, %zu pairs, %zu edges in %.2f s (%s)\n",
                s.rf.model.count, s.instances.c_str(), s.edgeRuleUsed.c_str(), g.instances.size(), g.pairs.size(), edges, total,
                s.stagesText().c_str());
    // segment: the text from the scene's first ground-truth relationship with a support predicate.
    std::string text;
    try {
      const GroundTruthGraph gt = loadGroundTruthGraph(s.rf.dataDir);
      for (const auto& t : gt.triples)
        if (text.empty() && (t.predicate == "standing on" || t.predicate == "lying on" || t.predicate == "hanging on"))
          text = "the " + gt.classOf.at(t.s) + " " + t.predicate + " the " + gt.classOf.at(t.o);
    } catch (const std::exception&) {}
    if (text.empty()) continue;
    const Dataset ds = loadDataset(s.rf.dataDir, s.rf.dataset);
    VulkanContext ctx(contextOptions(s.device));
    const auto s0 = clk::now();
    const SegmentResult r = segmentWithSetup(s, ctx, ds, text);
    std::printf("segment '%s', %zu Gaussians: %.2f s (%zu candidates, %zu kept)\n", text.c_str(), s.rf.model.count,
                ms(s0, clk::now()) / 1000.0, r.candidates.size(), r.kept.size());
  }
}

void benchFields(VulkanContext& ctx, const std::string& run, int steps, const Peaks& peak) {
  RunFiles rf = loadRun(run);
  FieldDecoders dec = loadRunFields(rf, run);
  Dataset ds = loadDataset(rf.dataDir, rf.dataset);
  const View& view = ds.train[0];
  const uint32_t C = rf.model.featureChannels;
  std::printf("run %s: %zu Gaussians, C = %u, training view %s (%dx%d)\n", run.c_str(), rf.model.count, C, view.camera.name.c_str(),
              view.camera.width, view.camera.height);
  FieldOptions fo = rf.options.fields;
  fo.enabled = true;
  RelationFieldObjective obj(ds, rf.dataDir, fo, rf.options.fit.seed);
  // Rows: C = 0, C in the whole view, C in the regions of the run's --field-area (those of its first field step).
  const std::vector<uint8_t> regions = obj.featureRegions(view, 0, fo.start);
  benchRow(ctx, rf.model, view.camera, view.rgb.pixels, steps, 0, peak);
  benchRow(ctx, rf.model, view.camera, view.rgb.pixels, steps, C, peak);
  if (!regions.empty()) {
    const size_t on = size_t(std::count(regions.begin(), regions.end(), uint8_t(1)));
    std::printf("the same with the latents in %zu of %zu regions of 16x16 (--field-area %.2f; the fwd/bwd rates count every pixel):\n", on,
                regions.size(), fo.area);
    benchRow(ctx, rf.model, view.camera, view.rgb.pixels, steps, C, peak, &regions);
  }
  // The field losses of one step (what `fit` adds on the host), without the decoders' update.
  SplatRasterizer raster(ctx, C, RasterKernels::Auto, true, rasterOptionsFromEnvironment());
  GaussianDeviceArrays dev(ctx, "bench.f.");
  FieldView fv = renderFieldView(raster, dev, rf.model, view.camera, rf.shDegree, rf.dataset.background);
  std::vector<double> host;
  std::vector<float> grad(fv.features.size());
  for (int it = 0; it <= steps; ++it) {
    std::fill(grad.begin(), grad.end(), 0.0f);
    auto t0 = clk::now();
    obj.evaluate(FeatureFrame{view, 0, fo.start + it, fv.features, fv.depth, fv.alpha}, grad, false);
    if (it > 0) host.push_back(ms(t0, clk::now()));
  }
  std::printf("field losses on the host (relation, instance, semantic; forward + backward of the decoders, %d pairs): %.2f ms\n", fo.pairs,
              median(host));
  // A relevancy map at 256x256 from the first test (else training) view, the query at the most central foreground pixel.
  Camera cam = (ds.test.empty() ? ds.train : ds.test)[0].camera;
  const float sx = 256.0f / float(cam.width), sy = 256.0f / float(cam.height);
  cam.width = cam.height = 256;
  cam.fx *= sx, cam.cx *= sx, cam.fy *= sy, cam.cy *= sy;
  HashTextEncoder enc;
  const bool hashEncoder = dec.encoderId == enc.id();
  std::vector<std::vector<float>> emb;
  if (hashEncoder) emb = enc.encode({"standing on", "none", "next to", "and"});
  else
    for (int k = 0; k < 4; ++k) emb.push_back(std::vector<float>(size_t(dec.textDim), k == 0 ? 1.0f : float(k) * 0.1f));  // timing only
  const std::vector<std::vector<float>> negatives(emb.begin() + 1, emb.end());
  const RelationTerms terms = relationTerms(dec, "standing on", emb[0], negatives, RelevancyMode::Vocabulary);
  std::vector<double> renderMs, decodeMs;
  FieldView big;
  QueryPoint qp;
  for (int it = 0; it <= steps; ++it) {
    auto t0 = clk::now();
    big = renderFieldView(raster, dev, rf.model, cam, rf.shDegree, rf.dataset.background);
    auto t1 = clk::now();
    if (it == 0) {
      double best = 1e30;
      for (int y = 0; y < 256; ++y)
        for (int x = 0; x < 256; ++x) {
          const double d = (x - 128.0) * (x - 128.0) + (y - 128.0) * (y - 128.0);
          if (big.alpha[size_t(y) * 256 + x] >= 0.5f && d < best) best = d, qp = queryAtPixel(big, x, y);
        }
      if (best == 1e30) throw std::runtime_error("bench --fields: the 256x256 view shows no object");
    }
    auto t2 = clk::now();
    if (dec.conditioned()) throw std::runtime_error("bench --fields: the conditioned design's maps are timed by query and eval, not here");
    auto rho = relationRelevancy(dec, big, qp, QueryRole::Subject, terms, 10.0f);
    auto t3 = clk::now();
    if (it > 0) renderMs.push_back(ms(t0, t1)), decodeMs.push_back(ms(t2, t3));
  }
  size_t fg = size_t(std::count_if(big.alpha.begin(), big.alpha.end(), [](float a) { return a >= 0.5f; }));
  std::printf("relevancy map 256x256 (%zu foreground pixels): render %.2f ms + decode %.2f ms = %.2f ms%s\n", fg, median(renderMs),
              median(decodeMs), median(renderMs) + median(decodeMs),
              hashEncoder ? "" : " (placeholder phrases: the run's encoder is not the hash encoder)");
  // Per-Gaussian relevancy: the run's model, and the model repeated up to >= 100k Gaussians (the cost is per Gaussian).
  const GaussianModel tiled = tiledModel(rf.model, 100000);
  for (const GaussianModel* m : {static_cast<const GaussianModel*>(&rf.model), &tiled}) {
    std::vector<double> t;
    for (int it = 0; it <= steps; ++it) {
      auto t0 = clk::now();
      auto g = gaussianRelationRelevancy(dec, *m, qp, QueryRole::Subject, terms, 10.0f);
      if (it > 0) t.push_back(ms(t0, clk::now()));
    }
    std::printf("per-Gaussian relevancy, %zu Gaussians: %.2f ms (%u threads)\n", m->count, median(t),
                std::clamp(std::thread::hardware_concurrency(), 1u, 8u));
  }
  benchSceneGraph(run, {&rf.model, &tiled});
}
}  // namespace

namespace {
struct BenchOptions {
  std::string gaussians = "10000,100000,500000", sizes = "200,400", plyScales = "1", ply, data, fields, device;
  int steps = 5, features = 0, view = 0;
};
const options::Table<BenchOptions>& benchCommandTable() {
  using B = BenchOptions;
  using options::number;
  static const options::Table<B> table = {
      options::text("--gaussians", "gaussians", &B::gaussians, "N,N", "synthetic scenes of these many Gaussians"),
      options::text("--sizes", "sizes", &B::sizes, "S,S", "square image sizes of the synthetic rows"),
      number("--steps", "steps", &B::steps, 1, 100000, "K", "timed steps per row (median; after one warm-up)"),
      number("--features", "features", &B::features, 0, 256, "C", "feature channels per Gaussian"),
      options::text("--ply", "ply", &B::ply, "FILE", "a real model (a fit's point_cloud.ply) instead of the synthetic scenes; with --data"),
      options::text("--data", "data", &B::data, "DATA", "the dataset whose training view --ply is stepped against"),
      number("--view", "view", &B::view, 0, 1e9, "I", "that training view"),
      options::text("--ply-scales", "ply_scales", &B::plyScales, "K,K",
                    "--ply rows with that view at K times its resolution (its target image repeated K x K per pixel)"),
      options::text("--fields", "fields", &B::fields, "RUN",
                    "the fields of a fitted run: step with and without channels, host losses, a 256x256 map, per-Gaussian relevancy"),
      cli::deviceOption(&B::device),
  };
  return table;
}

// "1,2,3" as numbers (each a positive integer).
template <class V>
std::vector<V> parseCountList(const std::string& flag, const std::string& s) {
  std::vector<V> out;
  std::stringstream ss(s);
  std::string tok;
  while (std::getline(ss, tok, ',')) {
    if (tok.empty() || tok.find_first_not_of("0123456789") != std::string::npos || tok.size() > 9)
      throw cli::UsageError("flag " + flag + " expects positive integers separated by commas, got '" + s + "'");
    out.push_back(V(std::stol(tok)));
  }
  if (out.empty()) throw cli::UsageError("flag " + flag + " is empty");
  return out;
}
}  // namespace

cli::CommandFlags benchCommandFlags() { return cli::commandFlags(benchCommandTable()); }

int runBench(int argc, char** argv) {
  BenchOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, benchCommandTable(), o);
  if (!a.positional().empty()) throw cli::UsageError("bench takes no arguments, only flags");
  const std::vector<size_t> counts = parseCountList<size_t>("--gaussians", o.gaussians);
  const std::vector<int> sizes = parseCountList<int>("--sizes", o.sizes);
  const std::vector<int> plyScales = parseCountList<int>("--ply-scales", o.plyScales);
  for (int k : plyScales)
    if (k < 1 || k > 16) throw cli::UsageError("--ply-scales: each factor 1..16, got " + std::to_string(k));
  const int steps = o.steps;
  const uint32_t C = uint32_t(o.features);
  if (o.ply.empty() != o.data.empty()) throw cli::UsageError("--ply FILE and --data DATA go together");
  VulkanContext ctx(contextOptions(o.device));
  const FmaPeak device = measureFmaPeak(ctx);
  const double nativePeak = measureNativeFmaPeak();
  // The kernels' fractions: against the highest figure (the device kernel's timestamps are trusted only as far as the
  // wall clock agrees, so the lower of those two counts for it).
  const double devicePeak = std::min(device.timestamps, device.wallClock);
  const double flops = std::max(devicePeak, nativePeak);
  const Bandwidth bw = measureBandwidth(ctx);
  // The bounds: the device kernel's figure as far as the wall clock agrees; the host's native copy for Adam.
  const Peaks peak{flops, std::min(bw.timestamps, bw.wallClock), std::max(bw.hostCopy, bw.hostInPlace)};
  std::printf(
      "device: %s, subgroup size %u; FMA peak %.1f GFLOP/s in a device kernel (%.1f by the wall clock), %.1f GFLOP/s in a "
      "native loop on %u host threads (fwd_peak / bwd_peak below are of %.1f); memory %.1f GB/s in a device copy (%.1f by the "
      "wall clock), on the host threads %.1f GB/s by memcpy and %.1f in place (the roofline's bounds: %.1f device, %.1f host); "
      "median of %d timed steps per row (after 1 warm-up), C = %u\n",
      ctx.deviceName().c_str(), ctx.subgroupSize(), device.timestamps, device.wallClock, nativePeak,
      std::max(1u, std::thread::hardware_concurrency()), flops, bw.timestamps, bw.wallClock, bw.hostCopy, bw.hostInPlace,
      peak.deviceBandwidth, peak.hostBandwidth, steps, C);
  if (!o.fields.empty()) {  // the relationship field of a fitted run
    benchFields(ctx, o.fields, steps, peak);
    return 0;
  }
  if (!o.ply.empty()) {  // a real model against a training view of its dataset
    GaussianModel m = readGaussianPly(o.ply);
    Dataset ds = loadDataset(o.data, DatasetOptions{});
    long v = o.view;
    if (v < 0 || size_t(v) >= ds.train.size())
      throw std::runtime_error("bench: --view " + std::to_string(v) + " is out of range: " + o.data + " has " +
                               std::to_string(ds.train.size()) + " training views");
    const View& view = ds.train[size_t(v)];
    std::printf("model: %s, view %s\n", o.ply.c_str(), view.camera.name.c_str());
    for (int k : plyScales) {
      Camera cam = view.camera;
      cam.width *= k;
      cam.height *= k;
      cam.fx *= float(k);
      cam.fy *= float(k);
      cam.cx *= float(k);
      cam.cy *= float(k);
      std::vector<float> target(size_t(cam.width) * cam.height * 3);
      for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x)
          for (int c = 0; c < 3; ++c)
            target[(size_t(y) * cam.width + x) * 3 + c] = view.rgb.pixels[(size_t(y / k) * view.camera.width + x / k) * 3 + c];
      benchRow(ctx, m, cam, target, steps, C, peak);
    }
    return 0;
  }
  for (int size : sizes)
    for (size_t n : counts) {
      std::vector<float> target(size_t(size) * size * 3, 0.5f);
      benchRow(ctx, benchScene(n, 7), benchCamera(size), target, steps, C, peak);
    }
  return 0;
}

}  // namespace splatrel
