#include "engine/raster/tile_binning.h"

#include <algorithm>

#include "engine/raster/raster_kernels.h"

namespace splatrel {

namespace {
uint32_t groups(size_t n, uint32_t per) { return uint32_t((n + per - 1) / per); }
constexpr uint32_t kEmitGroup = 128;  // local_size_x of emit_intersections
}  // namespace

uint32_t chooseBinningTile(const BinningInputs& in) {
  if (!in.smallAllowed || in.smallSlotBytes > in.slotLimit) return gpu::TILE_SIZE;
  const double maxGrowth = in.smallCounting ? kSmallTileMaxGrowthCounting : kSmallTileMaxGrowthRadix;
  return in.forceSmall || double(in.intersectionsSmall) <= maxGrowth * double(in.intersections16) ? gpu::SMALL_TILE_SIZE : gpu::TILE_SIZE;
}

TileBinning::TileBinning(VulkanContext& ctx, bool countingSort)
    : counting_(countingSort),
      emit_(std::make_unique<ComputeKernel>(ctx, raster_kernels::emitIntersections(), std::vector<uint32_t>{0u})),
      emitPacked_(std::make_unique<ComputeKernel>(ctx, raster_kernels::emitIntersections(), std::vector<uint32_t>{1u})),
      countTiles_(std::make_unique<ComputeKernel>(ctx, raster_kernels::countTileKeys())),
      scatterTiles_(std::make_unique<ComputeKernel>(ctx, raster_kernels::scatterTileKeys())),
      rangesFromOffsets_(std::make_unique<ComputeKernel>(ctx, raster_kernels::tileRangesFromOffsets())),
      ranges_(std::make_unique<ComputeKernel>(ctx, raster_kernels::tileRanges())),
      isectTile_(ctx, "isect_tile"),
      isectIndex_(ctx, "isect_index"),
      isectGauss_(ctx, "isect_gauss"),
      listGauss_(ctx, "list_gauss"),
      tileB_(ctx, "isect_tile_b"),
      indexB_(ctx, "isect_index_b"),
      tileRanges_(ctx, "tile_ranges"),
      countHist_(ctx, "tile_count_hist"),
      countOffsets_(ctx, "tile_count_offsets") {}

void TileBinning::reserve(size_t gaussians, size_t intersections, uint32_t tiles) {
  tileRanges_.reserve(size_t(tiles + 1) * 8);  // + the range of EmitIntersections' guard entries, past the grid
  isectTile_.reserve(intersections * 4);
  isectIndex_.reserve(intersections * 4);
  listGauss_.reserve(intersections * 4);
  if (counting(tiles, gaussians)) {
    const size_t entries = size_t(tiles + 1) * std::max(1u, groups(intersections, gpu::COUNTING_SORT_BLOCK));
    countHist_.reserve(entries * 4);
    countOffsets_.reserve((entries + 1) * 4);
  } else {
    isectGauss_.reserve(intersections * 4);
    tileB_.reserve(intersections * 4);
    indexB_.reserve(intersections * 4);
  }
}

void TileBinning::record(CommandSequence& seq, const gpu::RasterCamera& camera, const GpuBuffer& sortedIds, const GpuBuffer& offsets,
                         const GpuBuffer& splats, uint32_t n, uint32_t visible, uint32_t total, uint32_t tiles, GpuRadixSort& radix,
                         const GpuScan& scan) {
  // Tile ids with the guard entries' id past the grid.
  const uint32_t bins = tiles + 1;
  // Packed entries (one word each) where the counting sort takes them; the Gaussian binding is then unused.
  const bool packed = counting(tiles, n);
  gpu::RasterCamera emitCamera = camera;  // counts.x: the invocations (the visible Gaussians)
  emitCamera.counts.x = visible;
  seq.dispatch(Bindings(packed ? *emitPacked_ : *emit_, {{gpu::EMIT_SORTED_IDS, &sortedIds},
                                                         {gpu::EMIT_OFFSETS, &offsets},
                                                         {gpu::EMIT_ISECT_TILE, &isectTile_},
                                                         {gpu::EMIT_ISECT_GAUSS, packed ? &isectTile_ : &isectGauss_},
                                                         {gpu::EMIT_SPLATS, &splats}}),
               emitCamera, groups(visible, kEmitGroup));
  seq.mark("emit");
  if (packed) {
    const uint32_t blocks = std::max(1u, groups(total, gpu::COUNTING_SORT_BLOCK));
    const gpu::TileKeyArgs ka{total, blocks, bins};
    seq.dispatch(Bindings(*countTiles_, {{gpu::COUNT_TILES_KEYS, &isectTile_}, {gpu::COUNT_TILES_BLOCK_HIST, &countHist_}}), ka,
                 groups(blocks, 8));
    scan.record(seq, countHist_, nullptr, countOffsets_, bins * blocks);
    seq.dispatch(Bindings(*scatterTiles_, {{gpu::SCATTER_TILES_KEYS, &isectTile_},
                                           {gpu::SCATTER_TILES_BLOCK_OFFSETS, &countOffsets_},
                                           {gpu::SCATTER_TILES_ORDER, &isectIndex_},
                                           {gpu::SCATTER_TILES_GAUSS, &listGauss_}}),
                 ka, groups(blocks, 8));
    const gpu::OffsetRangeArgs ra{bins, blocks};
    seq.dispatch(
        Bindings(*rangesFromOffsets_, {{gpu::OFFSET_RANGES_BLOCK_OFFSETS, &countOffsets_}, {gpu::OFFSET_RANGES_RANGES, &tileRanges_}}), ra,
        groups(bins, 64));
    sortedIndex_ = &isectIndex_;
  } else {
    const bool inB = radix.record(seq, isectTile_, isectIndex_, tileB_, indexB_, total, 0, tiles);  // tile ids 0..tiles
    sortedIndex_ = inB ? &indexB_ : &isectIndex_;
    seq.fill(tileRanges_, 0, size_t(bins) * 8);
    const gpu::TileRangeArgs ra{total};
    seq.dispatch(Bindings(*ranges_, {{gpu::TILE_RANGES_KEYS, &(inB ? tileB_ : isectTile_)},
                                     {gpu::TILE_RANGES_ORDER, sortedIndex_},
                                     {gpu::TILE_RANGES_ISECT_GAUSS, &isectGauss_},
                                     {gpu::TILE_RANGES_RANGES, &tileRanges_},
                                     {gpu::TILE_RANGES_GAUSS, &listGauss_}}),
                 ra, groups(total, 256));
  }
  seq.mark("tile_sort");
}

size_t TileBinning::workBytes() const {
  size_t s = 0;
  for (const GpuBuffer* b :
       {&isectTile_, &isectIndex_, &isectGauss_, &listGauss_, &tileB_, &indexB_, &tileRanges_, &countHist_, &countOffsets_})
    s += b->capacity();
  return s;
}

}  // namespace splatrel
