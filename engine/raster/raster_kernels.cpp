#include "engine/raster/raster_kernels.h"

#include "engine/raster/raster_layout.h"

namespace splatrel::raster_kernels {

namespace {
constexpr VkFormat kFloat = VK_FORMAT_R32_SFLOAT, kVec3 = VK_FORMAT_R32G32B32_SFLOAT, kVec4 = VK_FORMAT_R32G32B32A32_SFLOAT,
                   kUint = VK_FORMAT_R32_UINT, kUvec4 = VK_FORMAT_R32G32B32A32_UINT;
constexpr uint32_t kCamera = sizeof(gpu::RasterCamera);  // the camera as push constants (raster_layout.h)
}  // namespace

using namespace gpu;

KernelLayout projectFwd() {
  return KernelLayout("project_fwd", PROJECT_FWD_BINDINGS, kCamera)
      .texels({{PROJECT_FWD_MEANS, kFloat},
               {PROJECT_FWD_LOG_SCALES, kFloat},
               {PROJECT_FWD_QUATS, kVec4},
               {PROJECT_FWD_OPACITY, kFloat},
               {PROJECT_FWD_SH, kVec4},
               {PROJECT_FWD_CANDIDATES, kUint}});
}

// Means and log-scales as one three-float texel per Gaussian: one fetch instead of three (docs/perf.md).
KernelLayout cullCandidates() {
  return KernelLayout("cull_candidates", CULL_BINDINGS, kCamera)
      .texels({{CULL_MEANS, kVec3}, {CULL_LOG_SCALES, kVec3}, {CULL_OPACITY, kFloat}});
}

KernelLayout expandCandidates() {
  return KernelLayout("expand_candidates", EXPAND_BINDINGS, sizeof(ExpandArgs)).texels({{EXPAND_MASKS, kUint}, {EXPAND_OFFSETS, kUint}});
}

KernelLayout radixCount() {
  return KernelLayout("radix_count", RADIX_COUNT_BINDINGS, sizeof(RadixArgs)).texels({{RADIX_COUNT_KEYS, kUint}});
}

KernelLayout radixScatter() {
  return KernelLayout("radix_scatter", RADIX_SCATTER_BINDINGS, sizeof(RadixArgs))
      .texels({{RADIX_SCATTER_KEYS_IN, kUint},
               {RADIX_SCATTER_VALS_IN, kUint},
               {RADIX_SCATTER_BLOCK_OFFSETS, kUint},
               {RADIX_SCATTER_THREAD_OFFSETS, kUint}});
}

KernelLayout scanExclusive() {
  return KernelLayout("scan_exclusive", SCAN_BINDINGS, sizeof(ScanArgs))
      .texels({{SCAN_IN, kUint}, {SCAN_GATHER, kUint}, {SCAN_PART_OFFSETS, kUint}});
}

KernelLayout compactVisible() {
  return KernelLayout("compact_visible", COMPACT_BINDINGS, sizeof(CompactArgs))
      .texels({{COMPACT_TILE_COUNTS, kUint}, {COMPACT_RANKS, kUint}, {COMPACT_DEPTH_KEYS, kUint}});
}

KernelLayout emitIntersections() {
  return KernelLayout("emit_intersections", EMIT_BINDINGS, kCamera)
      .texels({{EMIT_SORTED_IDS, kUint}, {EMIT_OFFSETS, kUint}, {EMIT_SPLATS, kVec4}});
}

KernelLayout countTileKeys() {
  return KernelLayout("count_tile_keys", COUNT_TILES_BINDINGS, sizeof(TileKeyArgs)).texels({{COUNT_TILES_KEYS, kUint}});
}

KernelLayout scatterTileKeys() {
  return KernelLayout("scatter_tile_keys", SCATTER_TILES_BINDINGS, sizeof(TileKeyArgs))
      .texels({{SCATTER_TILES_KEYS, kUint}, {SCATTER_TILES_BLOCK_OFFSETS, kUint}});
}

KernelLayout tileRangesFromOffsets() {
  return KernelLayout("tile_ranges_from_offsets", OFFSET_RANGES_BINDINGS, sizeof(OffsetRangeArgs))
      .texels({{OFFSET_RANGES_BLOCK_OFFSETS, kUint}});
}

KernelLayout tileRanges() {
  return KernelLayout("tile_ranges", TILE_RANGES_BINDINGS, sizeof(TileRangeArgs))
      .texels({{TILE_RANGES_KEYS, kUint}, {TILE_RANGES_ORDER, kUint}, {TILE_RANGES_ISECT_GAUSS, kUint}});
}

// The tile kernels do not read the tile list: its binding stays in the layout (a storage buffer) so that every
// forward (backward) kernel takes the same bindings.
KernelLayout rasterizeFwd() { return KernelLayout("rasterize_fwd", RASTER_FWD_BINDINGS, kCamera); }

KernelLayout rasterizeFwdSubgroup(bool vec4Features) {
  return KernelLayout("rasterize_fwd_subgroup", RASTER_FWD_BINDINGS, kCamera)
      .texels({{RASTER_FWD_SPLATS, kVec4},
               {RASTER_FWD_FEATURES, vec4Features ? kVec4 : kFloat},
               {RASTER_FWD_SORTED_INDEX, kUint},
               {RASTER_FWD_GAUSS, kUint},
               {RASTER_FWD_TILE_LIST, kUint}});
}

KernelLayout rasterizeBwd() { return KernelLayout("rasterize_bwd", RASTER_BWD_BINDINGS, kCamera); }

KernelLayout rasterizeBwdSubgroup(bool vec4Features) {
  return KernelLayout("rasterize_bwd_subgroup", RASTER_BWD_BINDINGS, kCamera)
      .texels({{RASTER_BWD_SPLATS, kVec4},
               {RASTER_BWD_FEATURES, vec4Features ? kVec4 : kFloat},
               {RASTER_BWD_SORTED_INDEX, kUint},
               {RASTER_BWD_GAUSS, kUint},
               {RASTER_BWD_OUT_RGBT, kVec4},
               {RASTER_BWD_OUT_COUNT, kUint},
               {RASTER_BWD_GRAD_RGBA, kVec4},
               {RASTER_BWD_GRAD_DEPTH, kFloat},
               {RASTER_BWD_GRAD_FEATURES, kFloat},
               {RASTER_BWD_TILE_LIST, kUint}});
}

KernelLayout accumulateGrads() {
  return KernelLayout("accumulate_grads", ACCUMULATE_BINDINGS, sizeof(AccumulateArgs))
      .texels({{ACCUMULATE_SORTED_IDS, kUint}, {ACCUMULATE_OFFSETS, kUint}, {ACCUMULATE_SLOTS, kVec4}});
}

KernelLayout projectBwd() {
  return KernelLayout("project_bwd", PROJECT_BWD_BINDINGS, kCamera)
      .texels({{PROJECT_BWD_MEANS, kFloat},
               {PROJECT_BWD_LOG_SCALES, kFloat},
               {PROJECT_BWD_QUATS, kVec4},
               {PROJECT_BWD_OPACITY, kFloat},
               {PROJECT_BWD_SH, kVec4},
               {PROJECT_BWD_TILE_COUNTS, kUint},
               {PROJECT_BWD_GRAD2D, kVec4},
               {PROJECT_BWD_VISIBLE_IDS, kUint}});
}

KernelLayout fmaPeak() { return KernelLayout("fma_peak", FMA_PEAK_BINDINGS, sizeof(FmaArgs)); }

KernelLayout streamCopy() { return KernelLayout("stream_copy", STREAM_COPY_BINDINGS, sizeof(StreamArgs)); }

}  // namespace splatrel::raster_kernels
