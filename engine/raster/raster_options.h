#pragma once
// How a SplatRasterizer runs: which kernels, which binning, which sorts. The defaults choose by device; the fields
// are for benchmarks and tests (the CLI and `bench` map the SPLATREL_* environment onto them:
// tools/raster_environment.h, docs/cli.md), never read from the environment here.
#include <cstddef>
#include <cstdint>

namespace splatrel {

// Which rasterize kernels run. Tile: rasterize_fwd/bwd.comp, a workgroup sharing batches of splats through shared
// memory (GPUs). Subgroup: rasterize_*_subgroup.comp, each SIMD subgroup walking the list on its own (CPU drivers).
// Auto picks by device type.
enum class RasterKernels { Auto, Tile, Subgroup };

// Whether the forward culls before it projects (CullCandidates, then ProjectFwd over the candidates only). Auto: on
// CPU drivers, where the previous forward of the rasterizer saw at most half of its Gaussians (or it is the first);
// On: wherever the device reads three-float texel buffers. The outputs are the same either way.
enum class CandidateCull { Auto, Off, On };

struct RasterOptions {
  RasterKernels forward = RasterKernels::Auto, backward = RasterKernels::Auto;  // kernels of each pass
  uint32_t tileSize = 0;                       // binning: 0 picks per render, 16 never bins 8x8, 8 bins 8x8 wherever the slots fit
  uint32_t forwardRows = 0, backwardRows = 0;  // rows per invocation of the subgroup kernels (1-16, power of 2); 0: by C
  uint32_t subgroupColumns = 1;                // columns per invocation of the subgroup kernels (one block = SG x columns pixels)
  bool radixTileSort = false;                  // sort tile ids with the radix sort where the counting sort would run (CPU drivers)
  uint32_t radixThreads = 0;                   // invocations per radix block (power of 2, <= 256; 256 is the GPU layout); 0: by device
  size_t slotLimit = 0;                        // bytes of one gradient slot buffer binding at most; 0: the device's limit
  bool oneBlockBackward = false;               // one gradient slot block per tile (the fallback for huge renders)
  // The backward also sums |dL/dmean2d| over pixels (record entries GRAD2D_ABS_MEAN2D..+1; absgrad densification).
  bool absMean2dGrad = false;
  CandidateCull candidateCull = CandidateCull::Auto;
};

}  // namespace splatrel
