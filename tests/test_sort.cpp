// The device sorts and scans alone (engine/raster/gpu_sort.h) and the binning choice as the pure function it is
// (engine/raster/tile_binning.h), against std::stable_sort, std::exclusive_scan and the rule written out.
#include <catch2/catch.hpp>

#include <algorithm>
#include <numeric>
#include <random>
#include <vector>

#include "engine/raster/gpu_sort.h"
#include "engine/raster/raster_kernels.h"
#include "engine/vulkan/command_sequence.h"
#include "engine/vulkan/compute_kernel.h"
#include "engine/raster/tile_binning.h"
#include "tests/gpu_fixture.h"

using namespace splatrel;

namespace {
// The permutation a stable sort by min(key - base, top) gives.
std::vector<uint32_t> hostOrder(const std::vector<uint32_t>& keys, uint32_t base, uint32_t top) {
  std::vector<uint32_t> idx(keys.size());
  std::iota(idx.begin(), idx.end(), 0u);
  std::stable_sort(idx.begin(), idx.end(),
                   [&](uint32_t a, uint32_t b) { return std::min(keys[a] - base, top) < std::min(keys[b] - base, top); });
  return idx;
}

struct SortResult {
  std::vector<uint32_t> keys, order;
};

SortResult deviceSort(GpuRadixSort& sort, const std::vector<uint32_t>& keys, uint32_t base, uint32_t top) {
  VulkanContext& ctx = test::gpu();
  GpuBuffer ka(ctx, "keys_a"), va(ctx, "vals_a"), kb(ctx, "keys_b"), vb(ctx, "vals_b");
  const size_t bytes = std::max<size_t>(1, keys.size()) * 4;
  ka.upload(keys.data(), bytes);
  for (GpuBuffer* b : {&va, &kb, &vb}) b->reserve(bytes);
  sort.reserve(keys.size());
  CommandSequence seq(ctx);
  seq.begin();
  const bool inB = sort.record(seq, ka, va, kb, vb, uint32_t(keys.size()), base, top);
  seq.submit();
  SortResult r;
  r.keys = (inB ? kb : ka).downloadVector<uint32_t>(keys.size());
  r.order = (inB ? vb : va).downloadVector<uint32_t>(keys.size());
  return r;
}
}  // namespace

TEST_CASE("radix sort: a stable permutation for every digit width and block layout", "[sort]") {
  VulkanContext& ctx = test::gpu();
  GpuScan scan(ctx);
  // The CPU drivers' layout (one subgroup per block) and the GPUs' (256 invocations, shared-memory scans).
  const uint32_t threads = GENERATE(0u, 256u);
  GpuRadixSort sort(ctx, scan, threads == 0 ? ctx.subgroupSize() : threads);
  std::mt19937 rng(7);
  struct Case {
    size_t n;
    uint32_t base, top;  // keys in [base, base + range): top decides the bits, so the digits and passes
  };
  // 1 pass of 4 bits, 2 of 5 (10-bit tile ids), 6 of 4 (24-bit depth keys); sizes around the 2048-key block.
  for (const Case c : {Case{1, 0, 15}, Case{2047, 0, 15}, Case{2049, 100, 1023}, Case{5000, 0, 1 << 24}, Case{300, 7, 3}}) {
    CAPTURE(c.n, c.base, c.top, sort.threads());
    std::vector<uint32_t> keys(c.n);
    // Few distinct values, so equal keys are common and stability is tested; some below base (they wrap past top
    // and clamp to it, as culled Gaussians' keys do) and some above base + top.
    std::uniform_int_distribution<uint32_t> d(0, c.top + 2);
    for (auto& k : keys) k = c.base + d(rng) / 3 * 3 - (d(rng) % 17 == 0 ? c.base + 1 : 0);
    const SortResult r = deviceSort(sort, keys, c.base, c.top);
    const std::vector<uint32_t> want = hostOrder(keys, c.base, c.top);
    REQUIRE(r.order == want);
    for (size_t i = 0; i < c.n; ++i) REQUIRE(r.keys[i] == keys[want[i]]);
  }
}

TEST_CASE("radix sort: the digit width takes 5 bits only where that saves a pass", "[sort]") {
  CHECK(GpuRadixSort::digitBits(4) == 4);
  CHECK(GpuRadixSort::digitBits(8) == 4);   // 2 passes either way
  CHECK(GpuRadixSort::digitBits(10) == 5);  // 2 instead of 3
  CHECK(GpuRadixSort::digitBits(24) == 5);  // 5 passes instead of 6
  CHECK(GpuRadixSort::digitBits(12) == 4);  // 3 passes either way
  CHECK(GpuRadixSort::passes(24, GpuRadixSort::digitBits(24)) == std::min(GpuRadixSort::passes(24, 4), GpuRadixSort::passes(24, 5)));
  CHECK(GpuRadixSort::passes(1, 4) == 1);
  CHECK(GpuRadixSort::passes(32, 4) == 8);
}

TEST_CASE("radix sort refuses a recording it was not sized for", "[sort]") {
  VulkanContext& ctx = test::gpu();
  GpuScan scan(ctx);
  GpuRadixSort sort(ctx, scan, ctx.subgroupSize());
  GpuBuffer ka(ctx, "keys_a"), va(ctx, "vals_a"), kb(ctx, "keys_b"), vb(ctx, "vals_b");
  for (GpuBuffer* b : {&ka, &va, &kb, &vb}) b->reserve(4 * 4096);
  CommandSequence seq(ctx);
  seq.begin();
  CHECK_THROWS_WITH(sort.record(seq, ka, va, kb, vb, 4096, 0, 255), Catch::Contains("without reserve()"));
  seq.submit();
  CHECK_THROWS_AS(GpuRadixSort(ctx, scan, 12), std::invalid_argument);
}

TEST_CASE("exclusive scan, direct and through a gather", "[sort]") {
  VulkanContext& ctx = test::gpu();
  GpuScan scan(ctx);
  std::mt19937 rng(3);
  for (uint32_t n : {1u, 255u, 256u, 257u, 16384u, 16385u, 70000u, 1100000u}) {  // one workgroup; 2, 5 and 64 parts
    CAPTURE(n);
    std::vector<uint32_t> in(n), gather(n);
    for (auto& v : in) v = rng() % 40;
    std::iota(gather.begin(), gather.end(), 0u);
    std::shuffle(gather.begin(), gather.end(), rng);
    GpuBuffer bin(ctx, "in"), bidx(ctx, "gather"), out(ctx, "out"), outG(ctx, "out_gather");
    bin.upload(in.data(), n * 4);
    bidx.upload(gather.data(), n * 4);
    out.reserve((n + 1) * 4);
    outG.reserve((n + 1) * 4);
    CommandSequence seq(ctx);
    seq.begin();
    scan.record(seq, bin, nullptr, out, n);
    scan.record(seq, bin, &bidx, outG, n);
    seq.submit();
    std::vector<uint32_t> want(n + 1, 0), wantG(n + 1, 0);
    for (uint32_t i = 0; i < n; ++i) {
      want[i + 1] = want[i] + in[i];
      wantG[i + 1] = wantG[i] + in[gather[i]];
    }
    REQUIRE(out.downloadVector<uint32_t>(n + 1) == want);
    REQUIRE(outG.downloadVector<uint32_t>(n + 1) == wantG);
  }
}

TEST_CASE("binning choice: 8x8 up to the growth its tile sort allows and only where its slots fit", "[sort]") {
  BinningInputs in;
  in.smallAllowed = true;
  in.intersections16 = 1000;
  in.slotLimit = 1 << 20;
  in.smallSlotBytes = 1000;
  auto at = [&](size_t small, bool counting) {
    in.intersectionsSmall = small;
    in.smallCounting = counting;
    return chooseBinningTile(in);
  };
  CHECK(at(1000, false) == 8);
  CHECK(at(size_t(1000 * kSmallTileMaxGrowthRadix), false) == 8);
  CHECK(at(size_t(1000 * kSmallTileMaxGrowthRadix) + 1, false) == 16);
  CHECK(at(size_t(1000 * kSmallTileMaxGrowthCounting), true) == 8);
  CHECK(at(size_t(1000 * kSmallTileMaxGrowthCounting) + 1, true) == 16);
  in.forceSmall = true;
  CHECK(at(100000, false) == 8);  // forced: whatever the growth
  in.smallSlotBytes = in.slotLimit + 1;
  CHECK(at(1000, false) == 16);  // ... but never past the slot buffer
  in.smallSlotBytes = 1000;
  in.smallAllowed = false;
  CHECK(at(500, true) == 16);  // the tile kernels bin 16x16 only
  in.smallAllowed = true;
  in.forceSmall = false;
  in.intersections16 = 0;
  CHECK(at(0, true) == 8);  // an empty render
}

TEST_CASE("stream copy (bench's bandwidth kernel) copies every vec4, and a stage counts its buffers' bytes once per dispatch", "[sort]") {
  VulkanContext& ctx = test::gpu();
  ComputeKernel k(ctx, raster_kernels::streamCopy());
  const size_t vec4s = 1000;  // not a multiple of the 256-wide group: the last group's tail is left alone
  std::vector<float> in(vec4s * 4);
  for (size_t i = 0; i < in.size(); ++i) in[i] = float(i) * 0.5f - 7.0f;
  GpuBuffer src(ctx, "copy_src"), dst(ctx, "copy_dst");
  src.uploadVector(in);
  dst.uploadVector(std::vector<float>(vec4s * 4 + 4, -1.0f));  // one vec4 more than the copy writes
  CommandSequence seq(ctx);
  seq.begin();
  seq.dispatch(Bindings(k).set(gpu::STREAM_COPY_SRC, src).set(gpu::STREAM_COPY_DST, dst), gpu::StreamArgs{uint32_t(vec4s)}, 4);
  seq.mark("copy");
  seq.fill(dst, 0u, 0);  // an empty fill moves nothing
  seq.dispatch(Bindings(k).set(gpu::STREAM_COPY_SRC, src).set(gpu::STREAM_COPY_DST, dst), gpu::StreamArgs{uint32_t(vec4s)}, 4);
  seq.dispatch(Bindings(k).set(gpu::STREAM_COPY_SRC, src).set(gpu::STREAM_COPY_DST, dst), gpu::StreamArgs{uint32_t(vec4s)}, 4);
  seq.mark("twice");
  seq.submit();
  const std::vector<float> out = dst.downloadVector<float>(vec4s * 4 + 4);
  CHECK(std::equal(in.begin(), in.end(), out.begin()));
  CHECK(out[vec4s * 4] == -1.0f);
  if (!seq.stageTimes().empty()) {  // the bytes come with the timestamps' labels
    const auto& bytes = seq.stageBytes();
    REQUIRE(bytes.size() == 2);
    CHECK(bytes[0].first == "copy");
    CHECK(bytes[0].second == double(src.used() + dst.used()));
    CHECK(bytes[1].second == 2.0 * double(src.used() + dst.used()));
    CHECK(src.used() == vec4s * 16);
  }
}
