// Struct layouts and constants shared by the C++ host code and the GLSL rasterizer kernels (std430).
// Included from GLSL (shaders/*.comp) and from C++; keep every member 16-byte aligned.
#ifndef SPLATREL_RASTER_LAYOUT_H
#define SPLATREL_RASTER_LAYOUT_H

#ifdef __cplusplus
#include <cstdint>
#include <glm/glm.hpp>
namespace splatrel::gpu {
using mat4 = glm::mat4;
using vec4 = glm::vec4;
using uvec4 = glm::uvec4;
using uint = uint32_t;
#define SR_CONST constexpr
#else
#define SR_CONST const
#endif

// Tiles of the tile kernels (GPUs) are 16x16 pixels: one workgroup of 256 invocations per tile. The subgroup kernels
// (CPU drivers) bin into 8x8 tiles, one subgroup's block each (splat_rasterizer.cpp says why); the binning tile size of
// a render is RasterCamera::counts.w while it rasterizes.
SR_CONST uint TILE_SIZE = 16;
SR_CONST uint SMALL_TILE_SIZE = 8;
// Tile ids (the padding id included) up to this many are sorted by one counting-sort pass (count_tile_keys.comp)
// instead of the radix sort; each counting invocation keeps this many counters. Keys per counting invocation: the
// exclusive scan then covers bins x keys / 8192 entries. The keys of the counting sort pack an entry in one word,
// tile id << ENTRY_TILE_SHIFT | Gaussian (one store per entry in EmitIntersections), for up to 2^22 Gaussians.
SR_CONST uint COUNTING_SORT_BINS = 1024;
SR_CONST uint COUNTING_SORT_BLOCK = 8192;
SR_CONST uint ENTRY_TILE_SHIFT = 22;
SR_CONST uint ENTRY_GAUSS_MASK = (1u << ENTRY_TILE_SHIFT) - 1u;
// Keys per workgroup of the radix sort (radix_common.glsl).
SR_CONST uint RADIX_BLOCK = 2048;
// 3DGS constants (graphdeco): near plane, low-pass added to the 2D covariance, alpha clamp and cut-offs.
SR_CONST float NEAR_PLANE = 0.2;
SR_CONST float LOW_PASS = 0.3;
SR_CONST float ALPHA_MAX = 0.99;
SR_CONST float ALPHA_MIN = 1.0 / 255.0;
SR_CONST float T_MIN = 1e-4;
// Projection Jacobian clamp: 1.3 x tan(fov/2), which bounds the error of the affine approximation.
SR_CONST float FOV_CLAMP = 1.3;
// Radius of the splat footprint in standard deviations.
SR_CONST float SIGMA_RADIUS = 3.0;
// SH coefficient slots stored per Gaussian: degree 3 = 16 per color channel.
SR_CONST uint SH_SLOTS = 16;
// Per-Gaussian screen-space gradient record: mean2d (2), conic (3), opacity (1), rgb (3), depth (1) (the
// GRAD2D_TERMS gradients), then the sums over pixels of |dL/dmean2d| of each pixel (2, gsplat's absgrad: zero unless
// the backward computes them), then C features. With C a multiple of 4 the stride is what it was without them.
SR_CONST uint GRAD2D_TERMS = 10;
SR_CONST uint GRAD2D_DEPTH = 9;  // the depth term: zero in a backward without a depth gradient (every training step)
SR_CONST uint GRAD2D_ABS_MEAN2D = 10;
SR_CONST uint GRAD2D_BASE = 12;
// Floats per gradient record in the slot and grad2d buffers: GRAD2D_BASE + C rounded up to whole vec4s, so the
// kernels can move records as vec4 (fewer, aligned accesses).
// (A macro in GLSL: with a function defined in this header, glslang 12 + lavapipe rendered SH colors wrongly.)
#ifdef __cplusplus
constexpr inline uint gradStride(uint C) { return (GRAD2D_BASE + C + 3u) / 4u * 4u; }
#else
#define gradStride(C) ((GRAD2D_BASE + (C) + 3u) / 4u * 4u)
#endif

// One camera for one render (world -> camera in OpenCV convention: x right, y down, z forward), passed as push
// constants: 128 bytes, the limit of lavapipe and most GPUs (the kernels compute the camera center from viewmat).
// Not a storage buffer (llvmpipe loads each member in a loop over the lanes) nor a uniform buffer (lavapipe 22.3
// leaked memory every step with one): docs/perf.md.
struct RasterCamera {
  mat4 viewmat;     // world -> camera, column-major
  vec4 intrinsics;  // fx, fy, cx, cy in pixels; pixel (i, j) has its center at (i + 0.5, j + 0.5)
  vec4 background;  // rgb added with the final transmittance
  uvec4 dims;       // width, height, tiles_x, tiles_y
  uvec4 counts;     // gaussians, sh degree, feature channels C, w: see SplatRasterizer::forward (tile sizes)
};

// A projected Gaussian.
struct Splat2D {
  vec4 xy_depth_opacity;  // mean2d x, y (pixels), view depth z, activated opacity
  vec4 conic_radius;      // inverse 2D covariance (A, B, C) with power = -0.5(A dx^2 + C dy^2) - B dx dy; support half-width x
  vec4 rgb;               // view-dependent color (SH + 0.5, clamped at 0); support half-height y
};

// Push constants of the kernels without the camera.
struct ScanArgs {  // scan_exclusive
  uint n;
  uint source;  // SCAN_PLAIN: in[i]; SCAN_GATHER_INPUT: in[gather_idx[i]] (tile counts in depth order); SCAN_FLAGS: in[i] != 0;
                // SCAN_BIT_COUNT: the set bits of in[i] (CullCandidates' masks)
  uint groups;  // workgroups, each over a contiguous part of the input
  uint mode;    // SCAN_WHOLE (one group), SCAN_REDUCE or SCAN_DOWNSWEEP
};
SR_CONST uint SCAN_WHOLE = 0, SCAN_REDUCE = 1, SCAN_DOWNSWEEP = 2;
SR_CONST uint SCAN_PLAIN = 0, SCAN_GATHER_INPUT = 1, SCAN_FLAGS = 2, SCAN_BIT_COUNT = 3;
struct CompactArgs {  // compact_visible
  uint n;
};
// CullCandidates tests CULL_CHUNK consecutive Gaussians per invocation, one bit each in one mask word.
SR_CONST uint CULL_CHUNK = 8;
struct ExpandArgs {  // expand_candidates
  uint chunks;       // mask words
};
struct TileKeyArgs {  // count_tile_keys, scatter_tile_keys
  uint keys;
  uint blocks;  // COUNTING_SORT_BLOCK keys each
  uint bins;    // tile ids, the guard id past the grid included
};
struct TileRangeArgs {  // tile_ranges
  uint intersections;
};
struct OffsetRangeArgs {  // tile_ranges_from_offsets
  uint bins;
  uint blocks;
};
struct AccumulateArgs {  // accumulate_grads
  uint gaussians;
  uint recordFloats;  // gradStride(C)
  uint blocks;        // gradient slots per intersection
};
struct FmaArgs {  // fma_peak
  uint iterations;
};
struct StreamArgs {  // stream_copy
  uint vec4s;
};

// Push constants of a radix sort pass. Keys are sorted as min(key - base, top): depth keys span a narrow range of
// float bits (lego: 24 of 32), so rebasing them saves passes; keys past the visible ones (culled) clamp to top.
struct RadixArgs {
  uint n;
  uint shift;
  uint nblocks;
  uint identity;  // 1: the values are the key indices (the first pass)
  uint base;
  uint top;
  uint pad0;
  uint pad1;
};

// Named bindings (descriptor set 0) of every kernel, used by its shader and by the host's kernel descriptions
// (engine/raster/raster_kernels.cpp), which give each binding its descriptor type. *_BINDINGS: the count.
// project_fwd.comp
// PROJECT_FWD_CANDIDATES: with CANDIDATES, invocation i takes Gaussian candidates[i] (ExpandCandidates' list).
SR_CONST uint PROJECT_FWD_MEANS = 0, PROJECT_FWD_LOG_SCALES = 1, PROJECT_FWD_QUATS = 2, PROJECT_FWD_OPACITY = 3, PROJECT_FWD_SH = 4,
              PROJECT_FWD_SPLATS = 5, PROJECT_FWD_TILE_COUNTS = 6, PROJECT_FWD_DEPTH_KEYS = 7, PROJECT_FWD_SMALL_TILE_COUNTS = 8,
              PROJECT_FWD_TOTALS = 9, PROJECT_FWD_CANDIDATES = 10, PROJECT_FWD_BINDINGS = 11;
// cull_candidates.comp, expand_candidates.comp
SR_CONST uint CULL_MEANS = 0, CULL_LOG_SCALES = 1, CULL_OPACITY = 2, CULL_MASKS = 3, CULL_BINDINGS = 4;
SR_CONST uint EXPAND_MASKS = 0, EXPAND_OFFSETS = 1, EXPAND_LIST = 2, EXPAND_IDS = 3, EXPAND_BINDINGS = 4;
// ProjectFwd's totals (16x16 and small-tile intersections, smallest and largest visible depth key, visible
// Gaussians) in TOTALS_SLOTS copies a cache line apart, workgroup w adding into copy w % TOTALS_SLOTS; the host combines them. One shared
// copy had both cores' atomics contend for one line: 5 of ProjectFwd's 26 ms at 500k Gaussians (docs/perf.md).
SR_CONST uint TOTALS_SLOTS = 256, TOTALS_STRIDE = 16;
// radix_count.comp, radix_scatter.comp
SR_CONST uint RADIX_COUNT_KEYS = 0, RADIX_COUNT_BLOCK_HIST = 1, RADIX_COUNT_THREAD_OFFSETS = 2, RADIX_COUNT_BINDINGS = 3;
SR_CONST uint RADIX_SCATTER_KEYS_IN = 0, RADIX_SCATTER_VALS_IN = 1, RADIX_SCATTER_BLOCK_OFFSETS = 2, RADIX_SCATTER_THREAD_OFFSETS = 3,
              RADIX_SCATTER_KEYS_OUT = 4, RADIX_SCATTER_VALS_OUT = 5, RADIX_SCATTER_BINDINGS = 6;
// scan_exclusive.comp
SR_CONST uint SCAN_IN = 0, SCAN_GATHER = 1, SCAN_PART_OFFSETS = 2, SCAN_OUT = 3, SCAN_PARTIALS = 4, SCAN_BINDINGS = 5;
// compact_visible.comp
SR_CONST uint COMPACT_TILE_COUNTS = 0, COMPACT_RANKS = 1, COMPACT_DEPTH_KEYS = 2, COMPACT_KEYS_OUT = 3, COMPACT_IDS_OUT = 4,
              COMPACT_VISIBLE_IDS = 5, COMPACT_BINDINGS = 6;
// emit_intersections.comp
SR_CONST uint EMIT_SORTED_IDS = 0, EMIT_OFFSETS = 1, EMIT_ISECT_TILE = 2, EMIT_ISECT_GAUSS = 3, EMIT_SPLATS = 4, EMIT_BINDINGS = 5;
// count_tile_keys.comp, scatter_tile_keys.comp, tile_ranges_from_offsets.comp, tile_ranges.comp
SR_CONST uint COUNT_TILES_KEYS = 0, COUNT_TILES_BLOCK_HIST = 1, COUNT_TILES_BINDINGS = 2;
SR_CONST uint SCATTER_TILES_KEYS = 0, SCATTER_TILES_BLOCK_OFFSETS = 1, SCATTER_TILES_ORDER = 2, SCATTER_TILES_GAUSS = 3,
              SCATTER_TILES_BINDINGS = 4;
SR_CONST uint OFFSET_RANGES_BLOCK_OFFSETS = 0, OFFSET_RANGES_RANGES = 1, OFFSET_RANGES_BINDINGS = 2;
SR_CONST uint TILE_RANGES_KEYS = 0, TILE_RANGES_ORDER = 1, TILE_RANGES_ISECT_GAUSS = 2, TILE_RANGES_RANGES = 3, TILE_RANGES_GAUSS = 4,
              TILE_RANGES_BINDINGS = 5;
// The intersection-list inputs every rasterize kernel reads, forward and backward, at the same bindings: per sorted
// list position its entry index (the backward's gradient slot: the forward kernels leave it unread) and its Gaussian.
SR_CONST uint RASTER_LIST_SPLATS = 0, RASTER_LIST_FEATURES = 1, RASTER_LIST_SORTED_INDEX = 2, RASTER_LIST_GAUSS = 3, RASTER_LIST_RANGES = 4;
// rasterize_fwd.comp and rasterize_fwd_subgroup.comp (the tile list: the subgroup kernel over listed tiles)
SR_CONST uint RASTER_FWD_SPLATS = RASTER_LIST_SPLATS, RASTER_FWD_FEATURES = RASTER_LIST_FEATURES,
              RASTER_FWD_SORTED_INDEX = RASTER_LIST_SORTED_INDEX, RASTER_FWD_GAUSS = RASTER_LIST_GAUSS,
              RASTER_FWD_RANGES = RASTER_LIST_RANGES, RASTER_FWD_OUT_RGBT = 5, RASTER_FWD_OUT_DEPTH = 6, RASTER_FWD_OUT_FEATURES = 7,
              RASTER_FWD_OUT_COUNT = 8, RASTER_FWD_TILE_LIST = 9, RASTER_FWD_LOOP_STATUS = 10, RASTER_FWD_BINDINGS = 11;
// rasterize_bwd.comp and rasterize_bwd_subgroup.comp
SR_CONST uint RASTER_BWD_SPLATS = RASTER_LIST_SPLATS, RASTER_BWD_FEATURES = RASTER_LIST_FEATURES,
              RASTER_BWD_SORTED_INDEX = RASTER_LIST_SORTED_INDEX, RASTER_BWD_GAUSS = RASTER_LIST_GAUSS,
              RASTER_BWD_RANGES = RASTER_LIST_RANGES, RASTER_BWD_OUT_RGBT = 5, RASTER_BWD_OUT_COUNT = 6, RASTER_BWD_GRAD_RGBA = 7,
              RASTER_BWD_GRAD_DEPTH = 8, RASTER_BWD_GRAD_FEATURES = 9, RASTER_BWD_SLOTS = 10, RASTER_BWD_TILE_LIST = 11,
              RASTER_BWD_LOOP_STATUS = 12, RASTER_BWD_BINDINGS = 13;
// The word of the loop-status buffer (both passes bind the same one) a kernel sets to 1 when its invocation's loop
// budget ran out on the device (loop_guard.glsl).
SR_CONST uint LOOP_STATUS_FWD = 0, LOOP_STATUS_BWD = 1;
// accumulate_grads.comp
SR_CONST uint ACCUMULATE_SORTED_IDS = 0, ACCUMULATE_OFFSETS = 1, ACCUMULATE_SLOTS = 2, ACCUMULATE_GRAD2D = 3, ACCUMULATE_BINDINGS = 4;
// project_bwd.comp
// PROJECT_BWD_VISIBLE_IDS: with INDIRECT, invocation i takes the i-th visible Gaussian (CompactVisible's, in index order, or the
// depth order's where the forward culled first).
SR_CONST uint PROJECT_BWD_MEANS = 0, PROJECT_BWD_LOG_SCALES = 1, PROJECT_BWD_QUATS = 2, PROJECT_BWD_OPACITY = 3, PROJECT_BWD_SH = 4,
              PROJECT_BWD_TILE_COUNTS = 5, PROJECT_BWD_GRAD2D = 6, PROJECT_BWD_GRAD_MEANS = 7, PROJECT_BWD_GRAD_LOG_SCALES = 8,
              PROJECT_BWD_GRAD_QUATS = 9, PROJECT_BWD_GRAD_OPACITY = 10, PROJECT_BWD_GRAD_RGB = 11, PROJECT_BWD_GRAD_FEATURES = 12,
              PROJECT_BWD_VISIBLE_IDS = 13, PROJECT_BWD_BINDINGS = 14;
// fma_peak.comp
SR_CONST uint FMA_PEAK_OUT = 0, FMA_PEAK_BINDINGS = 1;
SR_CONST uint STREAM_COPY_SRC = 0, STREAM_COPY_DST = 1, STREAM_COPY_BINDINGS = 2;

#ifdef __cplusplus
}  // namespace splatrel::gpu
#endif
#undef SR_CONST
#endif
