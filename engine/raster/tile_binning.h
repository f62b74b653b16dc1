#pragma once
// Tile binning: which tile size a render bins into (a pure function of the render's numbers), and the lists it bins
// into: EmitIntersections writes a (tile id, Gaussian) pair for every tile a depth-sorted Gaussian touches, a stable
// sort by tile id keeps each tile's list in depth order (a one-pass counting sort for grids of up to
// COUNTING_SORT_BINS tile ids on CPU drivers, else the radix sort), and each tile's [begin, end) in the sorted list.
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
  // Whether a grid of `tiles` tiles sorts its ids by the counting sort.
  bool counting(uint32_t tiles) const { return counting_ && tiles + 1 <= gpu::COUNTING_SORT_BINS; }
  // Sizes the lists for `intersections` entries over `tiles` tiles; before recording.
  void reserve(size_t intersections, uint32_t tiles);
  // Records emit, the sort by tile and the ranges for `n` Gaussians (sortedIds: depth order; offsets: each one's
  // first intersection; rects and splats from ProjectFwd) binned by `camera` (dims: the binning's tile grid). The
  // radix sort, where it is used, must be reserved for `intersections` keys. Marks the stages "emit", "tile_sort".
  void record(CommandSequence& seq, const gpu::RasterCamera& camera, const GpuBuffer& sortedIds, const GpuBuffer& offsets,
              const GpuBuffer& rects, const GpuBuffer& splats, uint32_t n, uint32_t intersections, uint32_t tiles, GpuRadixSort& radix,
              const GpuScan& scan);
  // The result of the last record: intersection indices in tile order, each intersection's Gaussian, per tile
  // its [begin, end) in the sorted indices.
  const GpuBuffer& sortedIndex() const { return *sortedIndex_; }
  const GpuBuffer& isectGauss() const { return isectGauss_; }
  const GpuBuffer& ranges() const { return tileRanges_; }
  size_t workBytes() const;

 private:
  bool counting_;
  std::unique_ptr<ComputeKernel> emit_, countTiles_, scatterTiles_, rangesFromOffsets_, ranges_;
  GpuBuffer isectTile_, isectIndex_, isectGauss_, tileB_, indexB_, tileRanges_, countHist_, countOffsets_;
  const GpuBuffer* sortedIndex_ = &isectIndex_;
};

}  // namespace splatrel
