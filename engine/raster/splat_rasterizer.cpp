#include "engine/raster/splat_rasterizer.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <thread>

#include "engine/raster/raster_kernels.h"

namespace splatrel {

namespace {
constexpr uint32_t kProjectGroup = 128;  // local_size_x of the per-Gaussian kernels
constexpr uint32_t kCullGroup = 64;      // local_size_x of CullCandidates and ExpandCandidates
// Shared memory budget per rasterizer workgroup: lavapipe offers 32 KiB; leave room for the small arrays.
constexpr uint32_t kSharedBudget = 24 * 1024;
// Rows per invocation of the subgroup kernels: a subgroup owns SG columns x rows. Each block re-walks the tile's
// list, while every hit costs all of the block's rows (they are unrolled and masked): the forward takes 8, the
// backward up to 16 where the binning is 16x16 (half the blocks: half the gradient slots for AccumulateSplatGrads
// to read); docs/perf.md has the measurements. The rows are unrolled with the feature channels inside, and LLVM's
// compile time grows faster than their product, so rows x (C + 8) stays <= 256 up to 32 channels. Above, fewer rows
// mean more blocks, so more gradient slots: at 64 channels the main job's 8x8 slots passed maxStorageBufferRange at
// 1 row, and the fallback (16x16 binning, the tile backward) took 10.7 s a step on lavapipe against 0.2 s at 4-8 rows
// (docs/perf.md); there rows x (C + 8) stays <= 640 (that bench at 8 x 64, kernel builds included, ran in 5.6 s).
uint32_t subgroupRows(uint32_t C, uint32_t maxRows) {
  const uint32_t budget = C > 32 ? 640 : 256;
  uint32_t rows = maxRows;
  while (rows > 1 && rows * (C + 8) > budget) rows /= 2;
  return rows;
}
// Columns per invocation (SG apart). 1: with 2 (one block = the whole tile on 8-lane SIMD) the accumulation halves
// but the rasterize kernels were slower on a half-trained lego (docs/perf.md), so it is a benchmarking option.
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
  for (int g = 0; g < kParamGroups; ++g) buf[g] = std::make_unique<GpuBuffer>(ctx, prefix + paramGroupName(ParamGroup(g)));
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
    : ctx_(&ctx),
      C_(featureChannels),
      featuresToGeometry_(featuresToGeometry),
      splats_(ctx, "splats"),
      tileCounts_(ctx, "tile_counts"),
      tileCountsSmall_(ctx, "tile_counts_8"),
      totals_(ctx, "isect_totals"),
      depthKeys_(ctx, "depth_keys"),
      ids_(ctx, "ids"),
      depthKeysB_(ctx, "depth_keys_b"),
      idsB_(ctx, "ids_b"),
      offsets_(ctx, "offsets"),
      outRgbT_(ctx, "out_rgbt"),
      outDepth_(ctx, "out_depth"),
      outFeat_(ctx, "out_features"),
      outCount_(ctx, "out_count"),
      gradRgba_(ctx, "grad_rgba"),
      gradDepth_(ctx, "grad_depth"),
      gradFeat_(ctx, "grad_features"),
      slots_(ctx, "grad_slots"),
      grad2d_(ctx, "grad2d"),
      rgbGrad_(ctx, "grad_rgb"),
      dummy_(ctx, "dummy"),
      visibleRanks_(ctx, "visible_ranks"),
      compactKeys_(ctx, "compact_keys"),
      visibleIds_(ctx, "visible_ids"),
      cullMasks_(ctx, "cull_masks"),
      cullRanks_(ctx, "cull_ranks"),
      regionTiles_(ctx, "region_tiles"),
      colorTiles_(ctx, "color_tiles"),
      loopStatus_(ctx, "loop_status") {
  if (C_ > 256) throw std::runtime_error("at most 256 feature channels are supported, asked for " + std::to_string(C_));
  // CPU drivers get the subgroup kernels where their SIMD width tiles a 16-pixel row (why: docs/architecture.md,
  // "What a load costs on llvmpipe").
  const bool cpu = ctx.properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU;
  cpu_ = cpu;
  candidateCull_ = options.candidateCull;
  // The counting sort of tile ids runs one invocation per 8192 keys with 1024 private counters: made for CPU
  // drivers; GPUs (one invocation per 8192 keys would idle them) keep the radix sort.
  bool countingTiles = cpu;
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
  absMean2d_ = options.absMean2dGrad;
  countingTiles = countingTiles && !options.radixTileSort;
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
  project_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::projectFwd());
  projectCandidates_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::projectFwd(), std::vector<uint32_t>{1u});
  // CullCandidates fetches means and scales as three-float texels, which Vulkan does not require of a device.
  VkFormatProperties rgb32{};
  vkGetPhysicalDeviceFormatProperties(ctx.physical(), VK_FORMAT_R32G32B32_SFLOAT, &rgb32);
  if (rgb32.bufferFeatures & VK_FORMAT_FEATURE_UNIFORM_TEXEL_BUFFER_BIT) {
    cull_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::cullCandidates());
    expand_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::expandCandidates());
  }
  compact_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::compactVisible());
  uint32_t radixThreads = cpu ? ctx.subgroupSize() : 256u;  // radix_common.glsl
  if (const uint32_t v = options.radixThreads; v >= 1 && v <= 256 && (v & (v - 1)) == 0)
    radixThreads = v;  // tests: the GPU layout on lavapipe
  scan_ = std::make_unique<GpuScan>(ctx);
  radix_ = std::make_unique<GpuRadixSort>(ctx, *scan_, radixThreads);
  binning_ = std::make_unique<TileBinning>(ctx, countingTiles);
  fwdRows_ = subgroupRows(C_, gpu::TILE_SIZE / 2);
  bwdRows_ = subgroupRows(C_, gpu::TILE_SIZE);
  rows(options.forwardRows, fwdRows_);
  rows(options.backwardRows, bwdRows_);
  // Tile kernels where a pass does not run the subgroup ones; those are built per binning on first use.
  if (!subgroupFwd_)
    rasterFwd_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::rasterizeFwd(), std::vector<uint32_t>{C_, fwdBatch_});
  if (!subgroupBwd_) rasterBwd_ = tileBackwardKernel();
  accumulate_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::accumulateGrads());
  projectBwd_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::projectBwd());
  projectBwdIndirect_ = std::make_unique<ComputeKernel>(ctx, raster_kernels::projectBwd(), std::vector<uint32_t>{1u});
  seq_ = std::make_unique<CommandSequence>(ctx);
  dummy_.reserve(16);
}

SplatRasterizer::~SplatRasterizer() = default;

std::unique_ptr<ComputeKernel> SplatRasterizer::subgroupKernel(bool backward, uint32_t rows, uint32_t cols, uint32_t tile, uint32_t featC,
                                                               bool tileList, bool depthGrad) const {
  // Features: vec4 texels where C is a multiple of 4 (FEAT_VEC4 in the shaders), the dummy buffer's float texel at C = 0.
  const bool vec4Features = featC > 0 && featC % 4 == 0;
  const uint32_t blockTest = rows * cols * ctx_->subgroupSize() < tile * tile ? 1u : 0u;  // blocks smaller than the tile
  std::vector<uint32_t> spec{featC, rows, tile * tile / (rows * cols), cols, tile, blockTest};
  if (backward) spec.insert(spec.end(), {featuresToGeometry_ ? 1u : 0u, tileList ? 1u : 0u, C_, absMean2d_ ? 1u : 0u, depthGrad ? 1u : 0u});
  else spec.push_back(tileList ? 1u : 0u);
  return std::make_unique<ComputeKernel>(
      *ctx_, backward ? raster_kernels::rasterizeBwdSubgroup(vec4Features) : raster_kernels::rasterizeFwdSubgroup(vec4Features), spec);
}

std::unique_ptr<ComputeKernel> SplatRasterizer::tileBackwardKernel() const {
  return std::make_unique<ComputeKernel>(
      *ctx_, raster_kernels::rasterizeBwd(),
      std::vector<uint32_t>{C_, bwdBatch_, numSubgroups_, featuresToGeometry_ ? 1u : 0u, absMean2d_ ? 1u : 0u});
}

std::unique_ptr<ComputeKernel> SplatRasterizer::oneBlockBackwardKernel(uint32_t tile, bool depthGrad) const {
  // One block per tile (all rows x tile / SG columns per lane) needs the fewest slots. Above 8 feature channels that
  // unroll would take minutes to compile, so there the tile kernel (also one slot per intersection) stands in where
  // the binning is its 16x16.
  if (C_ > 8 && tile == gpu::TILE_SIZE) return tileBackwardKernel();
  return subgroupKernel(true, tile, tile / ctx_->subgroupSize(), tile, C_, false, depthGrad);
}

SplatRasterizer::SubgroupKernels& SplatRasterizer::subgroupKernels(uint32_t tile) {
  auto& k = subgroupSets_[tile == gpu::TILE_SIZE ? 1 : 0];
  if (!k) {
    k = std::make_unique<SubgroupKernels>();
    if (subgroupFwd_) k->fwd = subgroupKernel(false, std::min(fwdRows_, tile), sgCols_, tile, C_, false);
    if (subgroupBwd_) k->blocks = backwardBlocks(tile);
  }
  return *k;
}

void SplatRasterizer::buildRegionKernels(SubgroupKernels& k, uint32_t tile) {
  if (k.regionFwd[0]) return;
  // The same layout as the kernels above, over listed tiles: [0] with the feature channels, [1] without them.
  for (int i = 0; i < 2; ++i) k.regionFwd[i] = subgroupKernel(false, std::min(fwdRows_, tile), sgCols_, tile, i == 0 ? C_ : 0u, true);
}

// The backward's region kernels of one depth variant: the blocks per tile of the full backward (one slot layout for
// both lists), [0] with the feature channels, [1] without them.
void SplatRasterizer::buildRegionBackward(SubgroupKernels& k, uint32_t tile, bool depthGrad) {
  auto& b = k.regionBwd[depthGrad ? 1 : 0];
  if (b[0]) return;
  for (int i = 0; i < 2; ++i) b[i] = subgroupKernel(true, backwardRows(tile), sgCols_, tile, i == 0 ? C_ : 0u, true, depthGrad);
}

// The forward and the backward rasterize kernels read the tile lists at the same bindings (RASTER_LIST_*).
Bindings SplatRasterizer::listInputs(const ComputeKernel& k, const GpuBuffer& features) const {
  return Bindings(k, {{gpu::RASTER_LIST_SPLATS, &splats_},
                      {gpu::RASTER_LIST_FEATURES, &features},
                      {gpu::RASTER_LIST_SORTED_INDEX, &binning_->sortedIndex()},
                      {gpu::RASTER_LIST_GAUSS, &binning_->listGauss()},
                      {gpu::RASTER_LIST_RANGES, &binning_->ranges()}});
}

void SplatRasterizer::dispatchRasterize(const ComputeKernel& all, const std::unique_ptr<ComputeKernel>* region, const GpuBuffer& features,
                                        const std::function<Bindings(const ComputeKernel&, const GpuBuffer&, const GpuBuffer&)>& bindings) {
  if (!regionMode_) {
    seq_->dispatch(bindings(all, features, dummy_), camPush_, tilesX_, tilesY_);
    return;
  }
  // Over the tiles of each list: [0] with the features, [1] without them (the dummy buffer stands in).
  const GpuBuffer* lists[2] = {&regionTiles_, &colorTiles_};
  for (int i = 0; i < 2; ++i)
    if (regionCounts_[i])
      seq_->dispatch(bindings(*region[i], i == 0 ? features : dummy_, *lists[i]), camPush_, tilesX_, groups(regionCounts_[i], tilesX_));
}

uint32_t SplatRasterizer::backwardBlocks(uint32_t tile) const {
  return subgroupBwd_ ? tile * tile / (backwardRows(tile) * sgCols_ * ctx_->subgroupSize()) : 1u;
}

size_t SplatRasterizer::slotBytes(size_t intersections, uint32_t blocks) const {
  return std::max<size_t>(1, intersections) * blocks * gpu::gradStride(C_) * 4;
}

void SplatRasterizer::forward(const Camera& cam, const GaussianDeviceArrays& params, size_t n, int shDegree, const glm::vec3& background,
                              const std::vector<uint8_t>* featureRegions) {
  if (cam.width <= 0 || cam.height <= 0) throw std::runtime_error("camera '" + cam.name + "' has no size");
  if (shDegree < 0 || shDegree > 3) throw std::runtime_error("SH degree must be 0..3");
  const glm::uvec2 grid = regionGrid(cam.width, cam.height);
  if (featureRegions && featureRegions->size() != size_t(grid.x) * grid.y)
    throw std::runtime_error("forward: " + std::to_string(featureRegions->size()) + " feature regions for a " + std::to_string(grid.x) +
                             " x " + std::to_string(grid.y) + " grid");
  cam_ = cam;
  n_ = n;
  shDegree_ = shDegree;
  pixels_ = size_t(cam.width) * cam.height;

  splats_.reserve(n * sizeof(gpu::Splat2D));
  tileCounts_.reserve(n * 4);
  tileCountsSmall_.reserve(n * 4);
  totals_.reserve(gpu::TOTALS_SLOTS * gpu::TOTALS_STRIDE * 4);
  loopStatus_.reserve(8);
  depthKeys_.reserve(n * 4);
  ids_.reserve(n * 4);
  offsets_.reserve((n + 1) * 4);
  outRgbT_.reserve(pixels_ * 16);
  outDepth_.reserve(pixels_ * 4);
  outFeat_.reserve(pixels_ * 4 * std::max(1u, C_));
  outCount_.reserve(pixels_ * 4);

  fwdTimes_.clear();
  fwdBytes_.clear();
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
  static const std::vector<uint32_t> totalsInit = [] {  // each copy's identities: sums 0, smallest key ~0, largest 0
    std::vector<uint32_t> v(gpu::TOTALS_SLOTS * gpu::TOTALS_STRIDE, 0u);
    for (uint32_t t = 0; t < gpu::TOTALS_SLOTS; ++t) v[t * gpu::TOTALS_STRIDE + 2] = 0xFFFFFFFFu;
    return v;
  }();
  totals_.uploadVector(totalsInit);
  auto collect = [&] {
    for (auto& t : seq_->stageTimes()) fwdTimes_.push_back(t);
    for (auto& b : seq_->stageBytes()) fwdBytes_.push_back(b);
  };
  // Culling first (CullCandidates: a superset of what ProjectFwd keeps, in index order), then ProjectFwd over those
  // only. The tile counts of the others are the zeros ProjectFwd would have written; their depth keys and splats
  // are not read.
  culledFirst_ =
      n > 0 && cull_ && (candidateCull_ == CandidateCull::On || (candidateCull_ == CandidateCull::Auto && cpu_ && mostlyCulled_));
  uint32_t projected = uint32_t(n);
  if (culledFirst_) {
    const uint32_t chunks = groups(n, gpu::CULL_CHUNK);
    cullMasks_.reserve(size_t(chunks) * 4);
    cullRanks_.reserve((size_t(chunks) + 1) * 4);
    visibleIds_.reserve(n * 4);
    seq_->begin();
    seq_->fill(tileCounts_, 0, n * 4);
    if (maySmall) seq_->fill(tileCountsSmall_, 0, n * 4);
    seq_->dispatch(Bindings(*cull_, {{gpu::CULL_MEANS, &params[ParamGroup::Means]},
                                     {gpu::CULL_LOG_SCALES, &params[ParamGroup::LogScales]},
                                     {gpu::CULL_OPACITY, &params[ParamGroup::OpacityLogits]},
                                     {gpu::CULL_MASKS, &cullMasks_}}),
                   camPush_, groups(chunks, kCullGroup));
    scan_->recordBitCounts(*seq_, cullMasks_, cullRanks_, chunks);
    seq_->dispatch(Bindings(*expand_, {{gpu::EXPAND_MASKS, &cullMasks_},
                                       {gpu::EXPAND_OFFSETS, &cullRanks_},
                                       {gpu::EXPAND_LIST, &visibleIds_},
                                       {gpu::EXPAND_IDS, &ids_}}),
                   gpu::ExpandArgs{chunks}, groups(chunks, kCullGroup));
    seq_->mark("project");
    seq_->submit();
    collect();
    cullRanks_.download(&projected, 4, size_t(chunks) * 4);
    compactKeys_.reserve(std::max<size_t>(1, projected) * 4);
    camPush_.counts.x = projected;
  }
  seq_->begin();
  seq_->dispatch(
      Bindings(culledFirst_ ? *projectCandidates_ : *project_, {{gpu::PROJECT_FWD_MEANS, &params[ParamGroup::Means]},
                                                                {gpu::PROJECT_FWD_LOG_SCALES, &params[ParamGroup::LogScales]},
                                                                {gpu::PROJECT_FWD_QUATS, &params[ParamGroup::Quats]},
                                                                {gpu::PROJECT_FWD_OPACITY, &params[ParamGroup::OpacityLogits]},
                                                                {gpu::PROJECT_FWD_SH, &params[ParamGroup::ShCoeffs]},
                                                                {gpu::PROJECT_FWD_SPLATS, &splats_},
                                                                {gpu::PROJECT_FWD_TILE_COUNTS, &tileCounts_},
                                                                {gpu::PROJECT_FWD_DEPTH_KEYS, culledFirst_ ? &compactKeys_ : &depthKeys_},
                                                                {gpu::PROJECT_FWD_SMALL_TILE_COUNTS, &tileCountsSmall_},
                                                                {gpu::PROJECT_FWD_TOTALS, &totals_},
                                                                {gpu::PROJECT_FWD_CANDIDATES, culledFirst_ ? &visibleIds_ : &dummy_}}),
      camPush_, groups(projected, kProjectGroup));
  seq_->mark("project");
  seq_->submit();
  collect();
  const std::vector<uint32_t> copies = totals_.downloadVector<uint32_t>(totalsInit.size());
  uint32_t totals[5] = {0u, 0u, 0xFFFFFFFFu, 0u, 0u};
  for (uint32_t t = 0; t < gpu::TOTALS_SLOTS; ++t) {
    const uint32_t* c = &copies[t * gpu::TOTALS_STRIDE];
    totals[0] += c[0];
    totals[1] += c[1];
    totals[2] = std::min(totals[2], c[2]);
    totals[3] = std::max(totals[3], c[3]);
    totals[4] += c[4];
  }
  // The culled sort last (their keys clamp past the largest visible one): the stages after the sort that work per
  // Gaussian in depth order take the first visible_.
  visible_ = totals[4];
  mostlyCulled_ = 2 * visible_ <= n;
  const uint32_t total16 = totals[0], totalSmall = totals[1];
  // Depth keys rebased on the smallest visible one; culled Gaussians (key ~0) clamp to one past the largest.
  const uint32_t keyBase = totals[2] <= totals[3] ? totals[2] : 0u;
  const uint32_t keyTop = totals[2] <= totals[3] ? totals[3] - totals[2] + 1u : 0u;
  // The binning: a pure function of this render's numbers (tile_binning.h).
  BinningInputs bin;
  bin.smallAllowed = maySmall;
  bin.forceSmall = forceSmall_;
  bin.smallCounting = binning_->counting(groups(cam.width, gpu::SMALL_TILE_SIZE) * groups(cam.height, gpu::SMALL_TILE_SIZE), n);
  bin.intersections16 = total16;
  bin.intersectionsSmall = totalSmall;
  bin.smallSlotBytes = slotBytes(totalSmall, backwardBlocks(gpu::SMALL_TILE_SIZE));
  bin.slotLimit = slotLimit_;
  binTile_ = chooseBinningTile(bin);
  const bool small = binTile_ == gpu::SMALL_TILE_SIZE;
  counts_ = small ? &tileCountsSmall_ : &tileCounts_;
  intersections_ = small ? totalSmall : total16;
  tilesX_ = groups(cam.width, binTile_);
  tilesY_ = groups(cam.height, binTile_);
  setCamera(binTile_, binTile_);
  const uint32_t total = uint32_t(intersections_), tiles = tilesX_ * tilesY_;
  // Every buffer phase 2 records is sized before recording: one that grew after a recorded dispatch used it would
  // leave that dispatch on the freed one. The radix sort serves the depth sort and, without the counting sort, the
  // tile sort: sized for the larger.
  binning_->reserve(n, total, tiles);
  radix_->reserve(std::max<size_t>(n, binning_->counting(tiles, n) ? 0 : total));
  depthKeysB_.reserve(n * 4);
  idsB_.reserve(n * 4);
  // Where a view sees at most half of the Gaussians, the depth sort takes the visible ones only (CompactVisible),
  // and the backward's ProjectBwd walks them in index order; where the forward culled first, the sort takes the
  // candidates ProjectFwd keyed and ProjectBwd walks the visible ones in depth order.
  compacted_ = culledFirst_ || 2 * visible_ <= n;
  listed_ = culledFirst_ ? projected : visible_;
  if (compacted_ && !culledFirst_) {
    visibleRanks_.reserve((n + 1) * 4);
    compactKeys_.reserve(std::max<size_t>(1, visible_) * 4);
    visibleIds_.reserve(std::max<size_t>(1, visible_) * 4);
  }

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
  bool inB = false;
  if (culledFirst_) {  // the candidates' keys (ProjectFwd's, in list order) with their ids (ExpandCandidates')
    inB = radix_->record(*seq_, compactKeys_, ids_, depthKeysB_, idsB_, projected, keyBase, keyTop, true);
  } else if (compacted_) {
    scan_->recordFlags(*seq_, tileCounts_, visibleRanks_, uint32_t(n));
    seq_->dispatch(Bindings(*compact_, {{gpu::COMPACT_TILE_COUNTS, &tileCounts_},
                                        {gpu::COMPACT_RANKS, &visibleRanks_},
                                        {gpu::COMPACT_DEPTH_KEYS, &depthKeys_},
                                        {gpu::COMPACT_KEYS_OUT, &compactKeys_},
                                        {gpu::COMPACT_IDS_OUT, &ids_},
                                        {gpu::COMPACT_VISIBLE_IDS, &visibleIds_}}),
                   gpu::CompactArgs{uint32_t(n)}, groups(n, kProjectGroup));
    inB = radix_->record(*seq_, compactKeys_, ids_, depthKeysB_, idsB_, uint32_t(visible_), keyBase, keyTop, true);
  } else {
    inB = radix_->record(*seq_, depthKeys_, ids_, depthKeysB_, idsB_, uint32_t(n), keyBase, keyTop);
  }
  sortedIds_ = inB ? &idsB_ : &ids_;
  seq_->mark("depth_sort");
  scan_->record(*seq_, *counts_, sortedIds_, offsets_, uint32_t(visible_));  // where each Gaussian's entries go
  seq_->mark("scan");
  binning_->record(*seq_, camPush_, *sortedIds_, offsets_, splats_, uint32_t(n), uint32_t(visible_), total, tiles, *radix_, *scan_);
  // Every forward kernel takes the same bindings; the tile list is read only by the kernels over listed tiles.
  if (regionMode_) seq_->fill(outFeat_, 0, pixels_ * 4 * C_);
  seq_->fill(loopStatus_, 0, 8);
  SubgroupKernels* sk = subgroupFwd_ ? &subgroupKernels(binTile_) : nullptr;
  dispatchRasterize(sk ? *sk->fwd : *rasterFwd_, sk ? sk->regionFwd : nullptr, C_ ? params[ParamGroup::Features] : dummy_,
                    [&](const ComputeKernel& k, const GpuBuffer& features, const GpuBuffer& list) {
                      return listInputs(k, features)
                          .set({{gpu::RASTER_FWD_OUT_RGBT, &outRgbT_},
                                {gpu::RASTER_FWD_OUT_DEPTH, &outDepth_},
                                {gpu::RASTER_FWD_OUT_FEATURES, &outFeat_},
                                {gpu::RASTER_FWD_OUT_COUNT, &outCount_},
                                {gpu::RASTER_FWD_TILE_LIST, &list},
                                {gpu::RASTER_FWD_LOOP_STATUS, &loopStatus_}});
                    });
  seq_->mark("rasterize_fwd");
  seq_->submit();
  collect();
  checkLoopStatus(gpu::LOOP_STATUS_FWD, "forward");
}

void SplatRasterizer::checkLoopStatus(uint32_t word, const char* pass) const {
  uint32_t spent = 0;
  loopStatus_.download(&spent, 4, word * 4);
  if (spent)
    throw std::runtime_error(std::string("rasterize ") + pass + ": " + ctx_->deviceName() +
                             " ended the kernel's loops early (llvmpipe stops " +
                             "an invocation's loops after 65535 iterations in all, docs/loop_bounds.md), so the " +
                             std::to_string(cam_.width) + "x" + std::to_string(cam_.height) + " render with " +
                             std::to_string(intersections_) + " tile entries in " + std::to_string(tilesX_ * tilesY_) + " tiles and " +
                             std::to_string(C_) + " feature channels would be short; fewer Gaussians per tile or a GPU avoid it");
}

void SplatRasterizer::backward(const GaussianDeviceArrays& params, const PixelGrads& pg, GaussianDeviceArrays& grads) {
  if (pg.rgba.size() != pixels_ * 4) throw std::runtime_error("backward: rgba gradient has the wrong size");
  if (!pg.depth.empty() && pg.depth.size() != pixels_) throw std::runtime_error("backward: depth gradient has the wrong size");
  if (!pg.features.empty() && pg.features.size() != pixels_ * C_) throw std::runtime_error("backward: feature gradient has the wrong size");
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
  const int depthGrad = pg.depth.empty() ? 0 : 1;
  if (subgroupBwd_) {
    SubgroupKernels& k = subgroupKernels(binTile_);
    if (!k.bwd[depthGrad]) k.bwd[depthGrad] = subgroupKernel(true, backwardRows(binTile_), sgCols_, binTile_, C_, false, depthGrad);
    bwd = k.bwd[depthGrad].get();
    blocks = k.blocks;
    if (blocks > 1 && (forceOneBlock_ || slotBytes(intersections_, blocks) > slotLimit_)) {
      if (!k.oneBlockBwd[depthGrad]) k.oneBlockBwd[depthGrad] = oneBlockBackwardKernel(binTile_, depthGrad);
      bwd = k.oneBlockBwd[depthGrad].get();
      blocks = 1;
    }
    if (regionMode_) buildRegionBackward(k, binTile_, depthGrad);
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
  seq_->fill(loopStatus_, 0, 8);
  dispatchRasterize(*bwd, subgroupBwd_ ? subgroupKernels(binTile_).regionBwd[depthGrad] : nullptr,
                    C_ ? params[ParamGroup::Features] : dummy_,
                    [&](const ComputeKernel& k, const GpuBuffer& features, const GpuBuffer& list) {
                      return listInputs(k, features)
                          .set({{gpu::RASTER_BWD_OUT_RGBT, &outRgbT_},
                                {gpu::RASTER_BWD_OUT_COUNT, &outCount_},
                                {gpu::RASTER_BWD_GRAD_RGBA, &gradRgba_},
                                {gpu::RASTER_BWD_GRAD_DEPTH, &gradDepth_},
                                {gpu::RASTER_BWD_GRAD_FEATURES, &gradFeat_},
                                {gpu::RASTER_BWD_SLOTS, &slots_},
                                {gpu::RASTER_BWD_TILE_LIST, &list},
                                {gpu::RASTER_BWD_LOOP_STATUS, &loopStatus_}});
                    });
  seq_->mark("rasterize_bwd");
  const gpu::AccumulateArgs aa{uint32_t(visible_), V, blocks};
  seq_->dispatch(Bindings(*accumulate_, {{gpu::ACCUMULATE_SORTED_IDS, sortedIds_},
                                         {gpu::ACCUMULATE_OFFSETS, &offsets_},
                                         {gpu::ACCUMULATE_SLOTS, &slots_},
                                         {gpu::ACCUMULATE_GRAD2D, &grad2d_}}),
                 aa, groups(visible_, kProjectGroup));
  seq_->mark("accumulate");
  // Where the forward compacted, ProjectBwd runs over the visible ones only (CompactVisible's list in index order,
  // or where it culled first the head of the depth order) and the others' gradients are zero-filled (each
  // Gaussian's the same values in any order).
  gpu::RasterCamera bwdCam = camPush_;
  if (compacted_) {
    bwdCam.counts.x = uint32_t(visible_);
    for (ParamGroup g : {ParamGroup::Means, ParamGroup::LogScales, ParamGroup::Quats, ParamGroup::OpacityLogits})
      seq_->fill(grads[g], 0, n_ * shape.width(g) * 4);
    seq_->fill(rgbGrad_, 0, n_ * 3 * 4);
    if (C_) seq_->fill(grads[ParamGroup::Features], 0, n_ * C_ * 4);
  }
  seq_->dispatch(Bindings(compacted_ ? *projectBwdIndirect_ : *projectBwd_,
                          {{gpu::PROJECT_BWD_MEANS, &params[ParamGroup::Means]},
                           {gpu::PROJECT_BWD_LOG_SCALES, &params[ParamGroup::LogScales]},
                           {gpu::PROJECT_BWD_QUATS, &params[ParamGroup::Quats]},
                           {gpu::PROJECT_BWD_OPACITY, &params[ParamGroup::OpacityLogits]},
                           {gpu::PROJECT_BWD_SH, &params[ParamGroup::ShCoeffs]},
                           {gpu::PROJECT_BWD_TILE_COUNTS, counts_},
                           {gpu::PROJECT_BWD_GRAD2D, &grad2d_},
                           {gpu::PROJECT_BWD_GRAD_MEANS, &grads[ParamGroup::Means]},
                           {gpu::PROJECT_BWD_GRAD_LOG_SCALES, &grads[ParamGroup::LogScales]},
                           {gpu::PROJECT_BWD_GRAD_QUATS, &grads[ParamGroup::Quats]},
                           {gpu::PROJECT_BWD_GRAD_OPACITY, &grads[ParamGroup::OpacityLogits]},
                           {gpu::PROJECT_BWD_GRAD_RGB, &rgbGrad_},
                           {gpu::PROJECT_BWD_GRAD_FEATURES, &(C_ ? grads[ParamGroup::Features] : dummy_)},
                           {gpu::PROJECT_BWD_VISIBLE_IDS, !compacted_    ? &dummy_
                                                          : culledFirst_ ? sortedIds_
                                                                         : &visibleIds_}}),
                 bwdCam, groups(compacted_ ? visible_ : n_, kProjectGroup));
  seq_->mark("project_bwd");
  seq_->submit();
  bwdTimes_ = seq_->stageTimes();
  bwdBytes_ = seq_->stageBytes();
  checkLoopStatus(gpu::LOOP_STATUS_BWD, "backward");
}

namespace {
// Runs f(begin, end) over [0, n), on two threads above 16384 (element-wise work: the bits do not depend on it).
template <class F>
void halves(size_t n, F f) {
  if (n > 16384) {
    std::thread t(f, n / 2, n);
    f(0, n / 2);
    t.join();
  } else {
    f(0, n);
  }
}
}  // namespace

void SplatRasterizer::downloadGrads(const GaussianDeviceArrays& grads, const GaussianModel& params, GaussianModel& out,
                                    ShGradientRows& sh) const {
  if (params.count != n_ || out.count != n_) throw std::runtime_error("downloadGrads: the models do not match the last render");
  grads.download(out, false);
  sh.rgb = rgbGrad_.downloadVector<float>(n_ * 3);
  sh.dir.resize(n_ * 3);
  sh.degree = shDegree_;
  const auto& means = params.group(ParamGroup::Means);
  const glm::vec3 eye = cam_.center();
  // The same float expressions as ProjectBwd: the direction from the camera center.
  halves(n_, [&](size_t begin, size_t end) {
    for (size_t g = begin; g < end; ++g) {
      const glm::vec3 v = glm::vec3(means[3 * g], means[3 * g + 1], means[3 * g + 2]) - eye;
      const glm::vec3 d = v / glm::length(v);
      for (int k = 0; k < 3; ++k) sh.dir[3 * g + k] = d[k];
    }
  });
}

void SplatRasterizer::downloadGrads(const GaussianDeviceArrays& grads, const GaussianModel& params, GaussianModel& out) const {
  ShGradientRows sh;
  downloadGrads(grads, params, out, sh);
  auto& full = out.group(ParamGroup::ShCoeffs);
  halves(n_, [&](size_t begin, size_t end) {
    for (size_t g = begin; g < end; ++g) sh.row(g, &full[g * GaussianModel::kShSlots * 3]);
  });
}

std::vector<float> SplatRasterizer::readRgbT() const { return outRgbT_.downloadVector<float>(pixels_ * 4); }
std::vector<float> SplatRasterizer::readDepth() const { return outDepth_.downloadVector<float>(pixels_); }
std::vector<float> SplatRasterizer::readFeatures() const { return outFeat_.downloadVector<float>(pixels_ * C_); }
std::vector<uint32_t> SplatRasterizer::readCounts() const { return outCount_.downloadVector<uint32_t>(pixels_); }
std::vector<float> SplatRasterizer::readGrad2d() const {
  // AccumulateSplatGrads writes the records of the visible Gaussians only.
  const size_t V = gpu::gradStride(C_);
  std::vector<float> r = grad2d_.downloadVector<float>(n_ * V);
  const std::vector<uint32_t> tc = readTileCounts();
  for (size_t i = 0; i < n_; ++i)
    if (!tc[i]) std::fill(r.begin() + long(i * V), r.begin() + long((i + 1) * V), 0.0f);
  return r;
}
void SplatRasterizer::readMean2dGrads(bool absolute, std::vector<uint32_t>& gaussians, std::vector<glm::vec2>& grads) const {
  const size_t V = gpu::gradStride(C_), k = absolute ? gpu::GRAD2D_ABS_MEAN2D : 0;
  const std::vector<uint32_t> tc = readTileCounts();  // the binning's counts: a visible Gaussian may have none at 8x8
  gaussians.clear();
  grads.clear();
  if (compacted_ && grad2d_.hostVisible()) {  // the few visible ones' records, two floats each
    for (uint32_t g : visibleIds_.downloadVector<uint32_t>(listed_)) {
      if (!tc[g]) continue;
      glm::vec2 v;
      grad2d_.download(&v, sizeof v, (g * V + k) * 4);
      gaussians.push_back(g);
      grads.push_back(v);
    }
    return;
  }
  const std::vector<float> r = grad2d_.downloadVector<float>(n_ * V);
  for (size_t g = 0; g < n_; ++g)
    if (tc[g]) {
      gaussians.push_back(uint32_t(g));
      grads.push_back(glm::vec2(r[g * V + k], r[g * V + k + 1]));
    }
}

std::vector<uint32_t> SplatRasterizer::readTileCounts() const { return counts_->downloadVector<uint32_t>(n_); }
std::vector<gpu::Splat2D> SplatRasterizer::readSplats() const { return splats_.downloadVector<gpu::Splat2D>(n_); }

std::vector<uint32_t> SplatRasterizer::readTileLists(std::vector<glm::uvec2>& ranges) const {
  ranges = binning_->ranges().downloadVector<glm::uvec2>(size_t(tilesX_) * tilesY_);
  if (intersections_ == 0) return {};
  return binning_->listGauss().downloadVector<uint32_t>(intersections_);
}

PixelBlends SplatRasterizer::readPixelBlends(const std::vector<uint32_t>& pixels, float minWeight) const {
  std::vector<glm::uvec2> ranges;
  const std::vector<uint32_t> lists = readTileLists(ranges);
  return walkPixelBlends(readSplats(), lists, ranges, binTile_, cam_.width, cam_.height, pixels, minWeight);
}

size_t SplatRasterizer::workBytes() const {
  size_t s = radix_->workBytes() + binning_->workBytes();
  for (const GpuBuffer* b :
       {&splats_,  &tileCounts_,  &tileCountsSmall_, &totals_,     &depthKeys_,    &ids_,         &depthKeysB_, &idsB_,      &offsets_,
        &outRgbT_, &outDepth_,    &outFeat_,         &outCount_,   &gradRgba_,     &gradDepth_,   &gradFeat_,   &slots_,     &grad2d_,
        &rgbGrad_, &regionTiles_, &colorTiles_,      &loopStatus_, &visibleRanks_, &compactKeys_, &visibleIds_, &cullMasks_, &cullRanks_})
    s += b->capacity();
  return s;
}

}  // namespace splatrel
