#pragma once
// Tile binning: which tile size a render bins into (a pure function of the render's numbers), and the lists it bins
// into: EmitIntersections writes an entry (tile id, Gaussian) for every tile a depth-sorted Gaussian touches, sorted stably by tile id so
// that each tile's list keeps depth order, and each tile's [begin, end) in the sorted list. On CPU drivers, for grids
// of up to COUNTING_SORT_BINS tile ids, a one-pass counting sort of entries packed in one word each; else the radix
// sort of the tile ids.
#include <cstddef>
#include <cstdint>
#include <memory>

#include "engine/raster/gpu_sort.h"
#include "engine/raster/raster_layout.h"

namespace splatrel {

// What the binning choice depends on.
struct BinningInputs {
  bool smallAllowed = false;   // both passes run the subgroup kernels and a block fits an 8x8 tile
  bool forceSmall = false;     // 8x8 wherever its slots fit (tests, benchmarks)
  bool smallCounting = false;  // the 8x8 grid's tile ids would go through the counting sort
  size_t intersections16 = 0, intersectionsSmall = 0;
  size_t smallSlotBytes = 0;  // the backward's gradient slots at 8x8
  size_t slotLimit = 0;       // bytes one slot buffer may hold
};
// 8x8 binning costs emit and tile-sort work per intersection and saves list walks and gradient slots in the
// rasterize kernels: it is taken up to a growth in intersections over 16x16 that depends on how its tile ids are
// sorted (the limits measured in docs/perf.md), and only where its backward slots fit in one buffer.
uint32_t chooseBinningTile(const BinningInputs& in);
// The growth limits of chooseBinningTile: with the counting sort, with the radix sort.
constexpr double kSmallTileMaxGrowthCounting = 2.5, kSmallTileMaxGrowthRadix = 1.6;

class TileBinning {
 public:
  // `countingSort`: use the counting sort where the grid allows (CPU drivers).
  TileBinning(VulkanContext& ctx, bool countingSort);
  // Whether a grid of `tiles` tiles with `gaussians` Gaussians sorts its ids by the counting sort (its keys pack a
  // tile id and a Gaussian in one word).
  bool counting(uint32_t tiles, size_t gaussians) const {
    return counting_ && tiles + 1 <= gpu::COUNTING_SORT_BINS && gaussians <= size_t(gpu::ENTRY_GAUSS_MASK) + 1;
  }
  // Sizes the lists for `intersections` entries of `gaussians` Gaussians over `tiles` tiles; before recording.
  void reserve(size_t gaussians, size_t intersections, uint32_t tiles);
  // Records emit, the sort by tile and the ranges for `n` Gaussians of which the first `visible` in depth order
  // have entries (sortedIds: depth order; offsets: each one's first intersection, visible + 1 of them; the splats
  // from ProjectFwd) binned by `camera` (dims: the binning's tile grid). The
  // radix sort, where it is used, must be reserved for `intersections` keys. Marks the stages "emit", "tile_sort".
  void record(CommandSequence& seq, const gpu::RasterCamera& camera, const GpuBuffer& sortedIds, const GpuBuffer& offsets,
              const GpuBuffer& splats, uint32_t n, uint32_t visible, uint32_t intersections, uint32_t tiles, GpuRadixSort& radix,
              const GpuScan& scan);
  // The result of the last record, per sorted position: the entry's index (its gradient slot) and its Gaussian;
  // per tile its [begin, end) in the sorted list.
  const GpuBuffer& sortedIndex() const { return *sortedIndex_; }
  const GpuBuffer& listGauss() const { return listGauss_; }
  const GpuBuffer& ranges() const { return tileRanges_; }
  size_t workBytes() const;

 private:
  bool counting_;
  std::unique_ptr<ComputeKernel> emit_, emitPacked_, countTiles_, scatterTiles_, rangesFromOffsets_, ranges_;
  GpuBuffer isectTile_, isectIndex_, isectGauss_, listGauss_, tileB_, indexB_, tileRanges_, countHist_, countOffsets_;
  const GpuBuffer* sortedIndex_ = &isectIndex_;
};

}  // namespace splatrel
