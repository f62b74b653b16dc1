#include "engine/raster/splat_rasterizer.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>

#include "engine/raster/sh_basis.h"

namespace splatrel {

namespace {
using gpu::KernelArgs;
constexpr uint32_t kProjectGroup = 128;   // local_size_x of the per-Gaussian kernels
// 8x8 binning up to this many times the 16x16 intersections (forward()): where the 8x8 tile ids fit the counting
// sort, and where they need the radix sort.
constexpr double kSmallTileMaxGrowthCounting = 2.5, kSmallTileMaxGrowthRadix = 1.6;
constexpr uint32_t kRadixBlock = 2048;    // keys per radix workgroup (radix_common.glsl)
// Radix digits of 4 or 5 bits: a 5-bit pass costs ~1.35x a 4-bit one on lavapipe (32 counters per invocation), so
// a sort takes 5-bit digits only where that saves a pass: 10-bit tile ids (8x8 tiles of 200x200) in 2 passes
// instead of 3 (docs/perf.md).
uint32_t passesOf(uint32_t bits, uint32_t digit) { return std::max(1u, (bits + digit - 1) / digit); }
uint32_t digitBits(uint32_t bits) { return passesOf(bits, 5) < passesOf(bits, 4) ? 5u : 4u; }
// Shared memory budget per rasterizer workgroup: lavapipe offers 32 KiB; leave room for the small arrays.
constexpr uint32_t kSharedBudget = 24 * 1024;
// Rows per invocation of the subgroup kernels: a subgroup owns SG columns x rows. Measured on lavapipe (docs/perf.md):
// each block re-walks the tile's list, while every hit costs all of the block's rows (they are unrolled and masked).
// The forward takes 8 (16 measured 1.15x slower on the random bench scene binned 16x16, and on a half-trained lego
// 8 beat 16 by 10%). The backward takes up to 16 where the binning is 16x16: half the blocks write half the gradient
// slots, which AccumulateSplatGrads reads back (random 100k / 200: bwd +2 ms, accumulate -4 ms). The rows are
// unrolled with the feature channels inside, and LLVM's compile time grows faster than their product (C = 32: 6 s
// at 2 rows, 35 s at 8), so rows x (C + 8) stays <= 256.
uint32_t subgroupRows(uint32_t C, uint32_t maxRows) {
  uint32_t rows = maxRows;
  while (rows > 1 && rows * (C + 8) > 256) rows /= 2;
  return rows;
}
// Columns per invocation (SG apart). 1: with 2 (one block = the whole tile on 8-lane SIMD) the accumulation halves
// but the rasterize kernels took 1.2x longer on a half-trained lego (docs/perf.md), so it is a benchmarking option.
uint32_t subgroupCols(uint32_t sg, uint32_t asked) {
  uint32_t cols = std::max(1u, asked);
  while (cols > 1 && sg * cols > gpu::TILE_SIZE) cols /= 2;
  return cols;
}

uint32_t groups(size_t n, uint32_t per) { return uint32_t((n + per - 1) / per); }
uint32_t pow2Floor(uint32_t v) {
  uint32_t p = 1;
  while (p * 2 <= v) p *= 2;
  return p;
}
}  // namespace

GaussianDeviceArrays::GaussianDeviceArrays(VulkanContext& ctx, const std::string& prefix) {
  for (int g = 0; g < kParamGroups; ++g)
    buf[g] = std::make_unique<GpuBuffer>(ctx, prefix + paramGroupName(ParamGroup(g)));
}

void GaussianDeviceArrays::upload(const GaussianModel& m) {
  for (int g = 0; g < kParamGroups; ++g) {
    const auto& v = m.data[g];
    if (v.empty()) buf[g]->reserve(4);
    else buf[g]->upload(v.data(), v.size() * sizeof(float));
  }
}

void GaussianDeviceArrays::download(GaussianModel& m, bool withSh) const {
  for (int g = 0; g < kParamGroups; ++g)
    if (!m.data[g].empty() && (withSh || ParamGroup(g) != ParamGroup::ShCoeffs))
      buf[g]->download(m.data[g].data(), m.data[g].size() * sizeof(float));
}

bool SplatRasterizer::subgroupKernelsSupported(const VulkanContext& ctx) {
  const uint32_t sg = ctx.subgroupSize();
  return ctx.properties().apiVersion >= VK_API_VERSION_1_2 && sg >= 1 && sg <= gpu::TILE_SIZE && gpu::TILE_SIZE % sg == 0;
}

SplatRasterizer::SplatRasterizer(VulkanContext& ctx, uint32_t featureChannels, RasterKernels kernels, bool featuresToGeometry,
                                 const RasterOptions& options)
    : ctx_(&ctx), C_(featureChannels), featuresToGeometry_(featuresToGeometry),
      splats_(ctx, "splats"), rects_(ctx, "rects"), tileCounts_(ctx, "tile_counts"),
      tileCountsSmall_(ctx, "tile_counts_8"), totals_(ctx, "isect_totals"),
      depthKeys_(ctx, "depth_keys"), ids_(ctx, "ids"), depthKeysB_(ctx, "depth_keys_b"), idsB_(ctx, "ids_b"),
      offsets_(ctx, "offsets"), blockHist_(ctx, "radix_hist"), blockOffsets_(ctx, "radix_offsets"),
      threadOffsets_(ctx, "radix_thread_offsets"),
      isectTile_(ctx, "isect_tile"), isectIndex_(ctx, "isect_index"), isectGauss_(ctx, "isect_gauss"),
      tileB_(ctx, "isect_tile_b"), indexB_(ctx, "isect_index_b"), tileRanges_(ctx, "tile_ranges"),
      outRgbT_(ctx, "out_rgbt"), outDepth_(ctx, "out_depth"), outFeat_(ctx, "out_features"), outCount_(ctx, "out_count"),
      gradRgba_(ctx, "grad_rgba"), gradDepth_(ctx, "grad_depth"), gradFeat_(ctx, "grad_features"),
      slots_(ctx, "grad_slots"), grad2d_(ctx, "grad2d"), rgbGrad_(ctx, "grad_rgb"), dummy_(ctx, "dummy"),
      regionTiles_(ctx, "region_tiles"), colorTiles_(ctx, "color_tiles") {
  if (C_ > 256) throw std::runtime_error("at most 256 feature channels are supported, asked for " + std::to_string(C_));
  // CPU drivers (lavapipe) run every branch of a divergent `if` masked, and turn each buffer or shared-memory load
  // into a loop over the lanes: they get the subgroup kernels where their SIMD width tiles a 16-pixel row.
  const bool cpu = ctx.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU;
  // The counting sort of tile ids runs one invocation per 8192 keys with 1024 private counters: made for CPU
  // drivers (measured there); GPUs keep the radix sort.
  countingTiles_ = cpu;
  const bool subgroupOk = subgroupKernelsSupported(ctx);
  if (kernels == RasterKernels::Subgroup && !subgroupOk)
    throw std::runtime_error(std::string("device ") + ctx.deviceName() + " cannot run the subgroup rasterize kernels");
  auto layout = [&](RasterKernels pass) {
    const RasterKernels k = kernels != RasterKernels::Auto ? kernels : pass;
    if (k == RasterKernels::Tile) return false;
    if (k == RasterKernels::Subgroup) return subgroupOk;
    return cpu && subgroupOk;
  };
  subgroupFwd_ = layout(options.forward);
  subgroupBwd_ = layout(options.backward);
  forceOneBlock_ = options.oneBlockBackward;
  countingTiles_ = countingTiles_ && !options.radixTileSort;
  slotLimit_ = ctx.properties().limits.maxStorageBufferRange;
  if (options.slotLimit > 0) slotLimit_ = std::min<size_t>(slotLimit_, options.slotLimit);
  // Binning tile: 8x8 when both passes run the subgroup kernels and one block of SG x COLS columns fits it. Each
  // block walks its tile's list, and on lego most splats cover a few pixels: with 16x16 tiles a block walked 2.6
  // times the entries that touch it, and each tile's 4 blocks needed a gradient slot per entry (docs/perf.md).
  // forward() falls back to 16x16 for a render whose 8x8 slots would not fit in one buffer.
  preferredTile_ = gpu::TILE_SIZE;
  sgCols_ = subgroupCols(ctx.subgroupSize(), options.subgroupColumns);
  const uint32_t sgCols = ctx.subgroupSize() * sgCols_;
  if (subgroupFwd_ && subgroupBwd_ && sgCols <= gpu::SMALL_TILE_SIZE && gpu::SMALL_TILE_SIZE % sgCols == 0)
    preferredTile_ = gpu::SMALL_TILE_SIZE;
  // Benchmarks and tests: tile size 16 never bins 8x8, 8 bins 8x8 wherever the slots fit.
  if (options.tileSize == gpu::TILE_SIZE) preferredTile_ = gpu::TILE_SIZE;
  forceSmall_ = options.tileSize == gpu::SMALL_TILE_SIZE;
  binTile_ = preferredTile_;
  auto rows = [](uint32_t asked, uint32_t& v) {  // overrides of the subgroup rows: 1, 2, 4, 8, 16
    if (asked >= 1 && asked <= 16 && (asked & (asked - 1)) == 0) v = asked;
  };
  // Tile kernels: one invocation per pixel of a 16x16 tile.
  numSubgroups_ = std::max(1u, 256u / std::max(1u, ctx.subgroupSize()));
  const uint32_t shared = std::min<uint32_t>(kSharedBudget, ctx.properties().limits.maxComputeSharedMemorySize - 1024);
  fwdBatch_ = std::clamp(pow2Floor(shared / (48 + 4 * (C_ + 1))), 1u, 256u);
  const uint32_t V = gpu::GRAD2D_BASE + C_;
  bwdBatch_ = std::clamp(pow2Floor(shared / (52 + 4 * (C_ + 1) + 4 * numSubgroups_ * V)), 1u, 64u);
  const uint32_t kp = sizeof(KernelArgs);
  // Read-only inputs of the CPU-heavy kernels are uniform texel buffers (branch-free gathers on llvmpipe).
  // The camera goes to the kernels that read it as push constants (raster_layout.h).
  const uint32_t camBytes = sizeof(gpu::RasterCamera);
  const VkFormat noTexel = VK_FORMAT_UNDEFINED, vec4Texel = VK_FORMAT_R32G32B32A32_SFLOAT, floatTexel = VK_FORMAT_R32_SFLOAT,
                 uintTexel = VK_FORMAT_R32_UINT;
  project_ = std::make_unique<ComputeKernel>(ctx, "project_fwd", 11, camBytes, std::vector<uint32_t>{},
                                             std::vector<VkFormat>{floatTexel, floatTexel, vec4Texel, floatTexel, vec4Texel});
  radixThreads_ = cpu ? ctx.subgroupSize() : 256u;  // radix_common.glsl
  if (const uint32_t v = options.radixThreads; v >= 1 && v <= 256 && (v & (v - 1)) == 0) radixThreads_ = v;  // tests: the GPU layout on lavapipe
  const uint32_t oneSubgroup = radixThreads_ == ctx.subgroupSize() ? 1u : 0u;
  for (uint32_t d : {4u, 5u}) {
    radixCount_[d - 4] = std::make_unique<ComputeKernel>(ctx, "radix_count", 3, uint32_t(sizeof(gpu::RadixArgs)), std::vector<uint32_t>{radixThreads_, d, oneSubgroup},
                                                         std::vector<VkFormat>{uintTexel});
    radixScatter_[d - 4] = std::make_unique<ComputeKernel>(ctx, "radix_scatter", 6, uint32_t(sizeof(gpu::RadixArgs)), std::vector<uint32_t>{radixThreads_, d, oneSubgroup},
                                                           std::vector<VkFormat>{uintTexel, uintTexel, uintTexel, uintTexel});
  }
  scan_ = std::make_unique<ComputeKernel>(ctx, "scan_exclusive", 3, kp, std::vector<uint32_t>{},
                                          std::vector<VkFormat>{uintTexel, uintTexel});
  const VkFormat uvec4Texel = VK_FORMAT_R32G32B32A32_UINT;
  emit_ = std::make_unique<ComputeKernel>(ctx, "emit_intersections", 6, camBytes, std::vector<uint32_t>{},
                                          std::vector<VkFormat>{uintTexel, uintTexel, uvec4Texel, noTexel, noTexel, vec4Texel});
  countTiles_ = std::make_unique<ComputeKernel>(ctx, "count_tile_keys", 2, kp, std::vector<uint32_t>{}, std::vector<VkFormat>{uintTexel});
  scatterTiles_ = std::make_unique<ComputeKernel>(ctx, "scatter_tile_keys", 3, kp, std::vector<uint32_t>{},
                                                  std::vector<VkFormat>{uintTexel, uintTexel});
  rangesFromOffsets_ = std::make_unique<ComputeKernel>(ctx, "tile_ranges_from_offsets", 2, kp, std::vector<uint32_t>{},
                                                       std::vector<VkFormat>{uintTexel});
  ranges_ = std::make_unique<ComputeKernel>(ctx, "tile_ranges", 2, kp, std::vector<uint32_t>{}, std::vector<VkFormat>{uintTexel});
  fwdRows_ = subgroupRows(C_, gpu::TILE_SIZE / 2);
  bwdRows_ = subgroupRows(C_, gpu::TILE_SIZE);
  rows(options.forwardRows, fwdRows_);
  rows(options.backwardRows, bwdRows_);
  // Tile kernels where a pass does not run the subgroup ones; those are built per binning on first use.
  if (!subgroupFwd_)
    rasterFwd_ = std::make_unique<ComputeKernel>(ctx, "rasterize_fwd", 9, camBytes, std::vector<uint32_t>{C_, fwdBatch_});
  if (!subgroupBwd_) rasterBwd_ = tileBackwardKernel();
  accumulate_ = std::make_unique<ComputeKernel>(ctx, "accumulate_grads", 4, kp, std::vector<uint32_t>{},
                                                std::vector<VkFormat>{uintTexel, uintTexel, vec4Texel});
  projectBwd_ = std::make_unique<ComputeKernel>(ctx, "project_bwd", 13, camBytes, std::vector<uint32_t>{},
                                                std::vector<VkFormat>{floatTexel, floatTexel, vec4Texel, floatTexel, vec4Texel,
                                                                      uintTexel, vec4Texel});
  seq_ = std::make_unique<CommandSequence>(ctx);
  dummy_.reserve(16);
}

SplatRasterizer::~SplatRasterizer() = default;

std::unique_ptr<ComputeKernel> SplatRasterizer::subgroupKernel(const char* shader, bool backward, uint32_t rows,
                                                               uint32_t cols, uint32_t tile, uint32_t featC, bool tileList) const {
  // The camera as push constants; read-only inputs as uniform texel buffers: splats (3 vec4 each), features, sorted
  // index, isect -> Gaussian, in the backward the per-pixel forward outputs and gradients (5-9), and last the tile
  // list (forward 9, backward 11).
  const VkFormat vec4Texel = VK_FORMAT_R32G32B32A32_SFLOAT, floatTexel = VK_FORMAT_R32_SFLOAT, uintTexel = VK_FORMAT_R32_UINT,
                 storage = VK_FORMAT_UNDEFINED;
  // Features: vec4 texels where C is a multiple of 4 (FEAT_VEC4 in the shaders), the dummy buffer's float texel at C = 0.
  std::vector<VkFormat> formats{vec4Texel, featC > 0 && featC % 4 == 0 ? vec4Texel : floatTexel, uintTexel, uintTexel};
  if (backward) formats.insert(formats.end(), {storage, vec4Texel, uintTexel, vec4Texel, floatTexel, floatTexel, storage, uintTexel});
  else formats.insert(formats.end(), {storage, storage, storage, storage, storage, uintTexel});
  const uint32_t blockTest = rows * cols * ctx_->subgroupSize() < tile * tile ? 1u : 0u;  // blocks smaller than the tile
  std::vector<uint32_t> spec{featC, rows, tile * tile / (rows * cols), cols, tile, blockTest};
  if (backward) spec.insert(spec.end(), {featuresToGeometry_ ? 1u : 0u, tileList ? 1u : 0u, C_});
  else spec.push_back(tileList ? 1u : 0u);
  return std::make_unique<ComputeKernel>(*ctx_, shader, backward ? 12u : 10u, uint32_t(sizeof(gpu::RasterCamera)), spec, formats);
}

std::unique_ptr<ComputeKernel> SplatRasterizer::tileBackwardKernel() const {
  return std::make_unique<ComputeKernel>(*ctx_, "rasterize_bwd", 11, uint32_t(sizeof(gpu::RasterCamera)),
                                         std::vector<uint32_t>{C_, bwdBatch_, numSubgroups_, featuresToGeometry_ ? 1u : 0u});
}

std::unique_ptr<ComputeKernel> SplatRasterizer::oneBlockBackwardKernel(uint32_t tile) const {
  // One block per tile (all rows x tile / SG columns per lane) needs the fewest slots. Above 8 feature channels that
  // unroll would take minutes to compile, so there the tile kernel (also one slot per intersection) stands in where
  // the binning is its 16x16.
  if (C_ > 8 && tile == gpu::TILE_SIZE) return tileBackwardKernel();
  return subgroupKernel("rasterize_bwd_subgroup", true, tile, tile / ctx_->subgroupSize(), tile, C_, false);
}

SplatRasterizer::SubgroupKernels& SplatRasterizer::subgroupKernels(uint32_t tile) {
  auto& k = subgroupSets_[tile == gpu::TILE_SIZE ? 1 : 0];
  if (!k) {
    k = std::make_unique<SubgroupKernels>();
    if (subgroupFwd_) k->fwd = subgroupKernel("rasterize_fwd_subgroup", false, std::min(fwdRows_, tile), sgCols_, tile, C_, false);
    if (subgroupBwd_) {
      const uint32_t rows = std::min(bwdRows_, tile);
      k->blocks = tile * tile / (rows * sgCols_ * ctx_->subgroupSize());
      k->bwd = subgroupKernel("rasterize_bwd_subgroup", true, rows, sgCols_, tile, C_, false);
    }
  }
  return *k;
}

void SplatRasterizer::buildRegionKernels(SubgroupKernels& k, uint32_t tile) {
  if (k.regionFwd[0]) return;
  // The same layout as the kernels above (the same blocks per tile, so one slot layout), over listed tiles: [0] with
  // the feature channels, [1] without them.
  for (int i = 0; i < 2; ++i) {
    const uint32_t featC = i == 0 ? C_ : 0u;
    k.regionFwd[i] = subgroupKernel("rasterize_fwd_subgroup", false, std::min(fwdRows_, tile), sgCols_, tile, featC, true);
    k.regionBwd[i] = subgroupKernel("rasterize_bwd_subgroup", true, std::min(bwdRows_, tile), sgCols_, tile, featC, true);
  }
}

size_t SplatRasterizer::slotBytes(size_t intersections, uint32_t blocks) const {
  return std::max<size_t>(1, intersections) * blocks * gpu::gradStride(C_) * 4;
}

void SplatRasterizer::scanExclusive(CommandSequence& seq, const GpuBuffer& in, const GpuBuffer* gatherIdx, GpuBuffer& out,
                                    uint32_t n) {
  KernelArgs a{n, gatherIdx ? 1u : 0u, 0, 0};
  seq.dispatch(*scan_, {&in, gatherIdx ? gatherIdx : &dummy_, &out}, &a, 1);
}

bool SplatRasterizer::radixSort(CommandSequence& seq, GpuBuffer& keysA, GpuBuffer& valsA, GpuBuffer& keysB,
                                GpuBuffer& valsB, uint32_t n, uint32_t base, uint32_t top) {
  const uint32_t bits = std::max(1u, uint32_t(32 - __builtin_clz(std::max(1u, top))));  // bits of 0..top
  const uint32_t digit = digitBits(bits);
  const uint32_t passes = passesOf(bits, digit);  // at least one: it writes the permutation
  const uint32_t bins = 1u << digit;
  const uint32_t nblocks = std::max(1u, groups(n, kRadixBlock));
  blockHist_.reserve(size_t(bins) * nblocks * 4);
  blockOffsets_.reserve((size_t(bins) * nblocks + 1) * 4);
  threadOffsets_.reserve(size_t(bins) * nblocks * radixThreads_ * 4);
  keysB.reserve(size_t(n) * 4);
  valsB.reserve(size_t(n) * 4);
  GpuBuffer *kin = &keysA, *vin = &valsA, *kout = &keysB, *vout = &valsB;
  for (uint32_t p = 0; p < passes; ++p) {
    gpu::RadixArgs a{n, digit * p, nblocks, p == 0 ? 1u : 0u, base, top, 0, 0};
    seq.dispatch(*radixCount_[digit - 4], {kin, &blockHist_, &threadOffsets_}, &a, nblocks);
    scanExclusive(seq, blockHist_, nullptr, blockOffsets_, bins * nblocks);
    seq.dispatch(*radixScatter_[digit - 4], {kin, vin, &blockOffsets_, &threadOffsets_, kout, vout}, &a, nblocks);
    std::swap(kin, kout);
    std::swap(vin, vout);
  }
  return passes % 2 == 1;
}

void SplatRasterizer::forward(const Camera& cam, const GaussianDeviceArrays& params, size_t n, int shDegree,
                              const glm::vec3& background, const std::vector<uint8_t>* featureRegions) {
  if (cam.width <= 0 || cam.height <= 0) throw std::runtime_error("camera '" + cam.name + "' has no size");
  if (shDegree < 0 || shDegree > 3) throw std::runtime_error("SH degree must be 0..3");
  const glm::uvec2 grid = regionGrid(cam.width, cam.height);
  if (featureRegions && featureRegions->size() != size_t(grid.x) * grid.y)
    throw std::runtime_error("forward: " + std::to_string(featureRegions->size()) + " feature regions for a " +
                             std::to_string(grid.x) + " x " + std::to_string(grid.y) + " grid");
  cam_ = cam;
  n_ = n;
  shDegree_ = shDegree;
  pixels_ = size_t(cam.width) * cam.height;

  splats_.reserve(n * sizeof(gpu::Splat2D));
  rects_.reserve(n * 16);
  tileCounts_.reserve(n * 4);
  tileCountsSmall_.reserve(n * 4);
  totals_.reserve(16);
  depthKeys_.reserve(n * 4);
  ids_.reserve(n * 4);
  offsets_.reserve((n + 1) * 4);
  outRgbT_.reserve(pixels_ * 16);
  outDepth_.reserve(pixels_ * 4);
  outFeat_.reserve(pixels_ * 4 * std::max(1u, C_));
  outCount_.reserve(pixels_ * 4);

  fwdTimes_.clear();
  // Phase 1: project; count intersections at 16x16 and, where the subgroup kernels could bin 8x8, also at 8x8,
  // and find the range of the depth keys. Then pick the binning from the two counts (a pure function of this
  // render, so a resumed run makes the same choice).
  const bool maySmall = preferredTile_ == gpu::SMALL_TILE_SIZE;
  // counts.w: phase 1, the small tile size ProjectFwd also counts for (0: none); phase 2, the binning tile size.
  auto setCamera = [&](uint32_t tile, uint32_t countsW) {
    gpu::RasterCamera& rc = camPush_;
    rc = {};
    rc.viewmat = cam.viewmat;
    rc.intrinsics = glm::vec4(cam.fx, cam.fy, cam.cx, cam.cy);
    rc.background = glm::vec4(background, 0.0f);
    rc.dims = glm::uvec4(cam.width, cam.height, groups(cam.width, tile), groups(cam.height, tile));
    rc.counts = glm::uvec4(uint32_t(n), uint32_t(shDegree), C_, countsW);
  };
  setCamera(gpu::TILE_SIZE, maySmall ? gpu::SMALL_TILE_SIZE : 0);
  const uint32_t totalsInit[4] = {0u, 0u, 0xFFFFFFFFu, 0u};
  totals_.upload(totalsInit, sizeof(totalsInit));
  seq_->begin();
  seq_->dispatch(*project_,
                 {&params[ParamGroup::Means], &params[ParamGroup::LogScales], &params[ParamGroup::Quats],
                  &params[ParamGroup::OpacityLogits], &params[ParamGroup::ShCoeffs], &splats_, &rects_, &tileCounts_,
                  &depthKeys_, &tileCountsSmall_, &totals_},
                 &camPush_, groups(n, kProjectGroup));
  seq_->mark("project");
  seq_->submit();
  fwdTimes_ = seq_->stageTimes();
  uint32_t totals[4] = {0, 0, 0, 0};
  totals_.download(totals, sizeof(totals), 0);
  const uint32_t total16 = totals[0], totalSmall = totals[1];
  // Depth keys rebased on the smallest visible one; culled Gaussians (key ~0) clamp to one past the largest.
  const uint32_t keyBase = totals[2] <= totals[3] ? totals[2] : 0u;
  const uint32_t keyTop = totals[2] <= totals[3] ? totals[3] - totals[2] + 1u : 0u;
  // 8x8 binning costs emit and tile-sort work per intersection and saves list walks and gradient slots in the
  // rasterize kernels. Measured (docs/perf.md): with its tile ids counting-sorted (grids up to 1024 tiles) it was
  // as fast or faster up to 2.7x the 16x16 intersections (trained lego 1.35-1.42x: step -17..26%; random bench
  // scenes at 200x200, 1.8-2.2x: -3..9%, 2.7x: equal); radix-sorted it lost from 2.2x on (400x400: +50%). It is
  // taken up to those growths, and only where its one-slot-per-intersection backward fits in a buffer.
  const bool smallCounting = groups(cam.width, gpu::SMALL_TILE_SIZE) * groups(cam.height, gpu::SMALL_TILE_SIZE) + 1 <=
                                 gpu::COUNTING_SORT_BINS && countingTiles_;
  const double maxGrowth = smallCounting ? kSmallTileMaxGrowthCounting : kSmallTileMaxGrowthRadix;
  binTile_ = gpu::TILE_SIZE;
  if (maySmall && (forceSmall_ || double(totalSmall) <= maxGrowth * double(total16)) &&
      slotBytes(totalSmall, subgroupKernels(gpu::SMALL_TILE_SIZE).blocks) <= slotLimit_)
    binTile_ = gpu::SMALL_TILE_SIZE;
  const bool small = binTile_ == gpu::SMALL_TILE_SIZE;
  counts_ = small ? &tileCountsSmall_ : &tileCounts_;
  intersections_ = small ? totalSmall : total16;
  tilesX_ = groups(cam.width, binTile_);
  tilesY_ = groups(cam.height, binTile_);
  setCamera(binTile_, binTile_);
  const uint32_t total = uint32_t(intersections_), tiles = tilesX_ * tilesY_;
  tileRanges_.reserve(size_t(tiles + 1) * 8);  // + the range of EmitIntersections' guard entries, past the grid
  isectTile_.reserve(size_t(total) * 4);
  isectIndex_.reserve(size_t(total) * 4);
  isectGauss_.reserve(size_t(total) * 4);
  // Tile ids (with the guard entries' id past the grid) go through one counting-sort pass where there are few
  // enough of them, else through the radix sort.
  const uint32_t bins = tiles + 1;
  const bool counting = countingTiles_ && bins <= gpu::COUNTING_SORT_BINS;
  const uint32_t countBlocks = std::max(1u, groups(total, gpu::COUNTING_SORT_BLOCK));
  // Both sorts of phase 2 share the histogram buffers: sized for the larger before recording, so that neither
  // reallocates a buffer the other's recorded dispatches use.
  const size_t radixBlocks = std::max<size_t>(1, groups(std::max<size_t>(n, counting ? 0 : total), kRadixBlock));
  const size_t histEntries = std::max(32 * radixBlocks, counting ? size_t(bins) * countBlocks : 0);
  blockHist_.reserve(histEntries * 4);
  blockOffsets_.reserve((histEntries + 1) * 4);
  threadOffsets_.reserve(32 * radixBlocks * radixThreads_ * 4);

  // Feature regions: where both passes run the subgroup kernels with per-block slots (the backward's choice, made
  // here from the same numbers). The tile lists go up before recording (an upload may reallocate).
  regionMode_ = false;
  if (featureRegions && C_ > 0 && subgroupFwd_ && subgroupBwd_) {
    SubgroupKernels& k = subgroupKernels(binTile_);
    regionMode_ = !(k.blocks > 1 && (forceOneBlock_ || slotBytes(intersections_, k.blocks) > slotLimit_));
  }
  if (regionMode_) {
    buildRegionKernels(subgroupKernels(binTile_), binTile_);
    std::vector<uint32_t> lists[2] = {{0u}, {0u}};  // [0] tiles with features, [1] the others
    const uint32_t perRegion = kFeatureRegion / binTile_;
    for (uint32_t ty = 0; ty < tilesY_; ++ty)
      for (uint32_t tx = 0; tx < tilesX_; ++tx)
        lists[(*featureRegions)[size_t(ty / perRegion) * grid.x + tx / perRegion] ? 0 : 1].push_back(ty * tilesX_ + tx);
    GpuBuffer* bufs[2] = {&regionTiles_, &colorTiles_};
    for (int i = 0; i < 2; ++i) {
      regionCounts_[i] = uint32_t(lists[i].size() - 1);
      lists[i][0] = regionCounts_[i];
      bufs[i]->upload(lists[i].data(), lists[i].size() * 4);
    }
  }

  // Phase 2: sort by depth, emit (tile, Gaussian) pairs, sort them by tile, find tile ranges, blend.
  seq_->begin();
  bool inB = radixSort(*seq_, depthKeys_, ids_, depthKeysB_, idsB_, uint32_t(n), keyBase, keyTop);
  sortedIds_ = inB ? &idsB_ : &ids_;
  seq_->mark("depth_sort");
  scanExclusive(*seq_, *counts_, sortedIds_, offsets_, uint32_t(n));  // where each Gaussian's entries go
  seq_->dispatch(*emit_, {sortedIds_, &offsets_, &rects_, &isectTile_, &isectGauss_, &splats_}, &camPush_,
                 groups(n, kProjectGroup));
  seq_->mark("emit");
  if (counting) {
    KernelArgs ca{total, countBlocks, bins, 0};
    seq_->dispatch(*countTiles_, {&isectTile_, &blockHist_}, &ca, groups(countBlocks, 8));
    scanExclusive(*seq_, blockHist_, nullptr, blockOffsets_, bins * countBlocks);
    seq_->dispatch(*scatterTiles_, {&isectTile_, &blockOffsets_, &isectIndex_}, &ca, groups(countBlocks, 8));
    KernelArgs ra{bins, countBlocks, 0, 0};
    seq_->dispatch(*rangesFromOffsets_, {&blockOffsets_, &tileRanges_}, &ra, groups(bins, 64));
    sortedIndex_ = &isectIndex_;
  } else {
    bool tB = radixSort(*seq_, isectTile_, isectIndex_, tileB_, indexB_, total, 0, tiles);  // tile ids 0..tiles
    sortedIndex_ = tB ? &indexB_ : &isectIndex_;
    seq_->fill(tileRanges_, 0, size_t(tiles + 1) * 8);
    KernelArgs ra{total, 0, 0, 0};
    seq_->dispatch(*ranges_, {tB ? &tileB_ : &isectTile_, &tileRanges_}, &ra, groups(total, 256));
  }
  seq_->mark("tile_sort");
  if (regionMode_) {
    SubgroupKernels& k = subgroupKernels(binTile_);
    GpuBuffer* bufs[2] = {&regionTiles_, &colorTiles_};
    seq_->fill(outFeat_, 0, pixels_ * 4 * C_);
    for (int i = 0; i < 2; ++i)
      if (regionCounts_[i])
        seq_->dispatch(*k.regionFwd[i],
                       {&splats_, i == 0 ? &params[ParamGroup::Features] : &dummy_, sortedIndex_, &isectGauss_,
                        &tileRanges_, &outRgbT_, &outDepth_, &outFeat_, &outCount_, bufs[i]},
                       &camPush_, tilesX_, groups(regionCounts_[i], tilesX_));
  } else if (subgroupFwd_) {
    seq_->dispatch(*subgroupKernels(binTile_).fwd,
                   {&splats_, C_ ? &params[ParamGroup::Features] : &dummy_, sortedIndex_, &isectGauss_,
                    &tileRanges_, &outRgbT_, &outDepth_, &outFeat_, &outCount_, &dummy_},
                   &camPush_, tilesX_, tilesY_);
  } else {
    seq_->dispatch(*rasterFwd_,
                   {&splats_, C_ ? &params[ParamGroup::Features] : &dummy_, sortedIndex_, &isectGauss_,
                    &tileRanges_, &outRgbT_, &outDepth_, &outFeat_, &outCount_},
                   &camPush_, tilesX_, tilesY_);
  }
  seq_->mark("rasterize_fwd");
  seq_->submit();
  for (auto& t : seq_->stageTimes()) fwdTimes_.push_back(t);
}

void SplatRasterizer::backward(const GaussianDeviceArrays& params, const PixelGrads& pg, GaussianDeviceArrays& grads) {
  if (pg.rgba.size() != pixels_ * 4) throw std::runtime_error("backward: rgba gradient has the wrong size");
  if (!pg.depth.empty() && pg.depth.size() != pixels_) throw std::runtime_error("backward: depth gradient has the wrong size");
  if (!pg.features.empty() && pg.features.size() != pixels_ * C_)
    throw std::runtime_error("backward: feature gradient has the wrong size");
  const uint32_t V = gpu::gradStride(C_);  // floats per record
  gradRgba_.upload(pg.rgba.data(), pg.rgba.size() * 4);
  if (pg.depth.empty()) {
    std::vector<float> z(pixels_, 0.0f);
    gradDepth_.upload(z.data(), z.size() * 4);
  } else {
    gradDepth_.upload(pg.depth.data(), pg.depth.size() * 4);
  }
  if (C_) {
    if (pg.features.empty()) {
      std::vector<float> z(pixels_ * C_, 0.0f);
      gradFeat_.upload(z.data(), z.size() * 4);
    } else {
      gradFeat_.upload(pg.features.data(), pg.features.size() * 4);
    }
  } else {
    gradFeat_.reserve(4);
  }
  // Slots per intersection: one per block of the backward kernel, or one where that would pass
  // maxStorageBufferRange (128 MiB on lavapipe): then a one-block kernel, built on first use.
  const ComputeKernel* bwd = rasterBwd_.get();
  uint32_t blocks = 1;
  if (subgroupBwd_) {
    SubgroupKernels& k = subgroupKernels(binTile_);
    bwd = k.bwd.get();
    blocks = k.blocks;
    if (blocks > 1 && (forceOneBlock_ || slotBytes(intersections_, blocks) > slotLimit_)) {
      if (!k.oneBlockBwd) k.oneBlockBwd = oneBlockBackwardKernel(binTile_);
      bwd = k.oneBlockBwd.get();
      blocks = 1;
    }
  }
  const size_t slotSize = slotBytes(intersections_, blocks);
  slots_.reserve(slotSize);
  grad2d_.reserve(std::max<size_t>(1, n_) * V * 4);
  rgbGrad_.reserve(std::max<size_t>(1, n_) * 3 * 4);
  GaussianModel shape;
  shape.featureChannels = C_;
  for (int g = 0; g < kParamGroups; ++g)  // the SH group stays empty: see downloadGrads
    grads.buf[g]->reserve(ParamGroup(g) == ParamGroup::ShCoeffs ? 4 : std::max<size_t>(1, n_ * shape.width(ParamGroup(g))) * 4);

  seq_->begin();
  // The subgroup backward writes only the entries up to each block's last contribution.
  if (subgroupBwd_) seq_->fill(slots_, 0, slotSize);
  if (regionMode_) {
    SubgroupKernels& k = subgroupKernels(binTile_);
    GpuBuffer* bufs[2] = {&regionTiles_, &colorTiles_};
    for (int i = 0; i < 2; ++i)
      if (regionCounts_[i])
        seq_->dispatch(*k.regionBwd[i],
                       {&splats_, i == 0 ? &params[ParamGroup::Features] : &dummy_, sortedIndex_, &isectGauss_,
                        &tileRanges_, &outRgbT_, &outCount_, &gradRgba_, &gradDepth_, &gradFeat_, &slots_, bufs[i]},
                       &camPush_, tilesX_, groups(regionCounts_[i], tilesX_));
  } else if (bwd->bindings() == 12) {  // the subgroup kernels (with the unused tile list)
    seq_->dispatch(*bwd,
                   {&splats_, C_ ? &params[ParamGroup::Features] : &dummy_, sortedIndex_, &isectGauss_,
                    &tileRanges_, &outRgbT_, &outCount_, &gradRgba_, &gradDepth_, &gradFeat_, &slots_, &dummy_},
                   &camPush_, tilesX_, tilesY_);
  } else {
    seq_->dispatch(*bwd,
                   {&splats_, C_ ? &params[ParamGroup::Features] : &dummy_, sortedIndex_, &isectGauss_,
                    &tileRanges_, &outRgbT_, &outCount_, &gradRgba_, &gradDepth_, &gradFeat_, &slots_},
                   &camPush_, tilesX_, tilesY_);
  }
  seq_->mark("rasterize_bwd");
  KernelArgs aa{uint32_t(n_), V, blocks, 0};
  seq_->dispatch(*accumulate_, {sortedIds_, &offsets_, &slots_, &grad2d_}, &aa, groups(n_, kProjectGroup));
  seq_->mark("accumulate");
  seq_->dispatch(*projectBwd_,
                 {&params[ParamGroup::Means], &params[ParamGroup::LogScales], &params[ParamGroup::Quats],
                  &params[ParamGroup::OpacityLogits], &params[ParamGroup::ShCoeffs], counts_, &grad2d_,
                  &grads[ParamGroup::Means], &grads[ParamGroup::LogScales], &grads[ParamGroup::Quats],
                  &grads[ParamGroup::OpacityLogits], &rgbGrad_,
                  C_ ? &grads[ParamGroup::Features] : &dummy_},
                 &camPush_, groups(n_, kProjectGroup));
  seq_->mark("project_bwd");
  seq_->submit();
  bwdTimes_ = seq_->stageTimes();
}

void SplatRasterizer::downloadGrads(const GaussianDeviceArrays& grads, const GaussianModel& params, GaussianModel& out) const {
  if (params.count != n_ || out.count != n_) throw std::runtime_error("downloadGrads: the models do not match the last render");
  grads.download(out, false);
  const std::vector<float> rgb = rgbGrad_.downloadVector<float>(n_ * 3);
  const auto& means = params.group(ParamGroup::Means);
  auto& sh = out.group(ParamGroup::ShCoeffs);
  const glm::vec3 eye = cam_.center();
  const int degree = shDegree_;
  // The same float expressions as ProjectBwd: direction from the camera center, basis, times dL/d(rgb).
  auto expand = [&](size_t begin, size_t end) {
    float Y[16];
    for (size_t g = begin; g < end; ++g) {
      const glm::vec3 v = glm::vec3(means[3 * g], means[3 * g + 1], means[3 * g + 2]) - eye;
      const glm::vec3 d = v / glm::length(v);
      shBasis(d.x, d.y, d.z, degree, Y);
      float* o = &sh[g * GaussianModel::kShSlots * 3];
      for (uint32_t k = 0; k < GaussianModel::kShSlots; ++k)
        for (int j = 0; j < 3; ++j) o[3 * k + j] = Y[k] * rgb[3 * g + j];
    }
  };
  if (n_ > 16384) {  // element-wise: splitting over threads leaves the bits unchanged
    std::thread t(expand, n_ / 2, n_);
    expand(0, n_ / 2);
    t.join();
  } else {
    expand(0, n_);
  }
}

std::vector<float> SplatRasterizer::readRgbT() const { return outRgbT_.downloadVector<float>(pixels_ * 4); }
std::vector<float> SplatRasterizer::readDepth() const { return outDepth_.downloadVector<float>(pixels_); }
std::vector<float> SplatRasterizer::readFeatures() const { return outFeat_.downloadVector<float>(pixels_ * C_); }
std::vector<uint32_t> SplatRasterizer::readCounts() const { return outCount_.downloadVector<uint32_t>(pixels_); }
std::vector<float> SplatRasterizer::readGrad2d() const {
  return grad2d_.downloadVector<float>(n_ * gpu::gradStride(C_));
}
std::vector<uint32_t> SplatRasterizer::readTileCounts() const { return counts_->downloadVector<uint32_t>(n_); }
std::vector<gpu::Splat2D> SplatRasterizer::readSplats() const { return splats_.downloadVector<gpu::Splat2D>(n_); }

std::vector<uint32_t> SplatRasterizer::readTileLists(std::vector<glm::uvec2>& ranges) const {
  ranges = tileRanges_.downloadVector<glm::uvec2>(size_t(tilesX_) * tilesY_);
  std::vector<uint32_t> order = sortedIndex_ ? sortedIndex_->downloadVector<uint32_t>(intersections_) : std::vector<uint32_t>{};
  std::vector<uint32_t> gauss = isectGauss_.downloadVector<uint32_t>(intersections_);
  for (auto& o : order) o = gauss[o];
  return order;
}

size_t SplatRasterizer::workBytes() const {
  size_t s = 0;
  for (const GpuBuffer* b : {&splats_, &rects_, &tileCounts_, &tileCountsSmall_, &totals_, &depthKeys_, &ids_, &depthKeysB_, &idsB_, &offsets_,
                             &blockHist_, &blockOffsets_, &threadOffsets_, &isectTile_, &isectIndex_, &isectGauss_, &tileB_, &indexB_,
                             &tileRanges_, &outRgbT_, &outDepth_, &outFeat_, &outCount_, &gradRgba_, &gradDepth_,
                             &gradFeat_, &slots_, &grad2d_, &rgbGrad_, &regionTiles_, &colorTiles_})
    s += b->capacity();
  return s;
}

}  // namespace splatrel
