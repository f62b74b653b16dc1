#pragma once
// The tile-based splat rasterizer on Vulkan compute: device arrays of the Gaussians, forward and backward passes.
#include <algorithm>
#include <array>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "engine/raster/raster_options.h"
#include "engine/raster/camera.h"
#include "engine/raster/gaussian_model.h"
#include "engine/raster/gpu_sort.h"
#include "engine/raster/pixel_blends.h"
#include "engine/raster/raster_layout.h"
#include "engine/raster/sh_gradients.h"
#include "engine/raster/tile_binning.h"
#include "engine/vulkan/command_sequence.h"
#include "engine/vulkan/compute_kernel.h"
#include "engine/vulkan/gpu_buffer.h"

namespace splatrel {

// Device copies of the parameter groups (or of their gradients), one buffer per ParamGroup.
struct GaussianDeviceArrays {
  GaussianDeviceArrays(VulkanContext& ctx, const std::string& prefix);
  std::array<std::unique_ptr<GpuBuffer>, kParamGroups> buf;
  GpuBuffer& operator[](ParamGroup g) { return *buf[int(g)]; }
  const GpuBuffer& operator[](ParamGroup g) const { return *buf[int(g)]; }
  // Uploads every group of the model.
  void upload(const GaussianModel& m);
  // Downloads every group into m (which must already have the right size); withSh = false skips the SH group.
  void download(GaussianModel& m, bool withSh = true) const;
};

// Per-pixel gradients of the loss with respect to the rasterizer's outputs (host side, pixel-major).
struct PixelGrads {
  std::vector<float> rgba;      // 4 per pixel: dL/dr, dL/dg, dL/db, dL/d(alpha)
  std::vector<float> depth;     // 1 per pixel, may be empty (zero)
  std::vector<float> features;  // C per pixel, may be empty (zero)
};

// The tile-based differentiable splat rasterizer: a thin host wrapper per kernel, forward then backward.
// Forward: ProjectFwd -> depth radix sort (gpu_sort.h) -> scan of tile counts -> tile binning (tile_binning.h:
// EmitIntersections, sort by tile, ranges) -> RasterizeToPixelsFwd. Backward: RasterizeToPixelsBwd ->
// AccumulateSplatGrads -> ProjectBwd.
class SplatRasterizer {
 public:
  // featureChannels: C extra channels rendered per pixel, fixed for the rasterizer's life. featuresToGeometry:
  // whether the feature channels' pixel gradients also reach the geometry (through alpha); false gives the
  // features their gradients and the geometry only those of color and depth.
  // `kernels` other than Auto sets both passes; `options` (raster_options.h) tunes the rest.
  SplatRasterizer(VulkanContext& ctx, uint32_t featureChannels, RasterKernels kernels = RasterKernels::Auto, bool featuresToGeometry = true,
                  const RasterOptions& options = {});
  // True when the device can run the subgroup kernels (Vulkan 1.2, subgroup size dividing 16).
  static bool subgroupKernelsSupported(const VulkanContext& ctx);
  ~SplatRasterizer();

  // Renders n Gaussians from `cam`; outputs stay on the device until read. `featureRegions` (optional): where the
  // caller needs the feature channels, one flag per kFeatureRegion x kFeatureRegion pixels of the image
  // (row-major, regionGrid() of them). Tiles outside get the kernels without features: their feature outputs are
  // 0 and the next backward ignores their feature gradients; colors, depth, and inside the regions the features
  // and every gradient are those of a render without regions. A hint: kernels that cannot (the tile kernels,
  // the one-slot backward) render the features everywhere.
  void forward(const Camera& cam, const GaussianDeviceArrays& params, size_t n, int shDegree, const glm::vec3& background,
               const std::vector<uint8_t>* featureRegions = nullptr);
  static constexpr uint32_t kFeatureRegion = gpu::TILE_SIZE;
  // Regions across and down an image of width x height pixels.
  static glm::uvec2 regionGrid(int width, int height) {
    return {uint32_t(width + int(kFeatureRegion) - 1) / kFeatureRegion, uint32_t(height + int(kFeatureRegion) - 1) / kFeatureRegion};
  }
  // Whether the last forward skipped the features outside its regions.
  bool renderedRegions() const { return regionMode_; }
  // Back-propagates pixel gradients of the last forward into `grads` (resized to n Gaussians).
  void backward(const GaussianDeviceArrays& params, const PixelGrads& pixelGrads, GaussianDeviceArrays& grads);
  // Reads the gradients of the last backward into `out` (sized like `params`, the model it rendered). The device
  // leaves the SH group of `grads` alone and writes dL/d(rgb) per Gaussian; this multiplies it by the SH basis of
  // each view direction on the host (3 floats stored and read back per Gaussian instead of 48).
  void downloadGrads(const GaussianDeviceArrays& grads, const GaussianModel& params, GaussianModel& out) const;
  // The same with the SH group of `out` left alone (it may be empty): its gradient goes to `sh` as dL/d(rgb) and the
  // view directions, for Adam to expand row by row (sh_gradients.h).
  void downloadGrads(const GaussianDeviceArrays& grads, const GaussianModel& params, GaussianModel& out, ShGradientRows& sh) const;

  // Outputs of the last forward, pixel-major.
  std::vector<float> readRgbT() const;       // 4 per pixel: r, g, b (with background), transmittance T
  std::vector<float> readDepth() const;      // expected depth sum w_i z_i
  std::vector<float> readFeatures() const;   // C per pixel
  std::vector<uint32_t> readCounts() const;  // list entries walked up to the last contribution
  // Screen-space gradient records of the last backward: gradStride(C) floats per Gaussian (GRAD2D_BASE + C used;
  // zeros for the culled).
  std::vector<float> readGrad2d() const;
  // What densification accumulates from the last backward: the Gaussians with a tile count > 0 in index order and
  // their records' screen-space mean gradient (the first two floats, or with `absolute` the sums of the pixels'
  // magnitudes). Where the forward compacted, only those records are read.
  void readMean2dGrads(bool absolute, std::vector<uint32_t>& gaussians, std::vector<glm::vec2>& grads) const;
  // Gaussians the last forward did not cull (tile count > 0 at 16x16).
  size_t visibleCount() const { return visible_; }
  // Whether the last forward sorted a list only (the visible Gaussians where at most half are, or the candidates
  // where it culled first): the next backward's ProjectBwd then runs over those.
  bool sortedVisibleOnly() const { return compacted_; }
  // Whether the last forward culled before projecting (CullCandidates: ProjectFwd over the candidates only), and how
  // many candidates it projected.
  bool culledFirst() const { return culledFirst_; }
  size_t candidateCount() const { return culledFirst_ ? listed_ : n_; }
  // Per-Gaussian tile counts of the last forward (0 = culled).
  std::vector<uint32_t> readTileCounts() const;
  // The projected splats of the last forward (one per Gaussian; tile count 0 = culled).
  std::vector<gpu::Splat2D> readSplats() const;
  // The tile lists of the last forward: Gaussian ids in blending order, and per tile its [begin, end) in them.
  std::vector<uint32_t> readTileLists(std::vector<glm::uvec2>& ranges) const;
  // The Gaussians each of `pixels` blended in the last forward and their weights (pixel_blends.h), from a walk of
  // its tile lists on the host.
  PixelBlends readPixelBlends(const std::vector<uint32_t>& pixels, float minWeight = 0.0f) const;

  uint32_t featureChannels() const { return C_; }
  size_t intersections() const { return intersections_; }
  // Binning tile size in pixels of the last forward's tile lists (readTileLists): 8 with the subgroup kernels
  // (16 where 8x8 slots would not fit), else 16.
  uint32_t tileSize() const { return binTile_; }
  // Stage timings of the last forward and backward, milliseconds, from timestamp queries.
  const std::vector<std::pair<std::string, double>>& forwardTimes() const { return fwdTimes_; }
  const std::vector<std::pair<std::string, double>>& backwardTimes() const { return bwdTimes_; }
  // (stage, bytes) of the same stages (CommandSequence::stageBytes): the memory roofline's numerators.
  const std::vector<std::pair<std::string, double>>& forwardBytes() const { return fwdBytes_; }
  const std::vector<std::pair<std::string, double>>& backwardBytes() const { return bwdBytes_; }
  // Bytes of device memory held by the rasterizer's work buffers.
  size_t workBytes() const;

 private:
  // The subgroup rasterize kernels for one binning tile size, and the backward's gradient slots per intersection.
  struct SubgroupKernels {
    std::unique_ptr<ComputeKernel> fwd;
    // The backward kernels by [a depth gradient given] (without one the depth term is not summed), built on first use.
    std::unique_ptr<ComputeKernel> bwd[2], oneBlockBwd[2];
    // Renders with feature regions: over a tile list, [0] with the feature channels, [1] without (first use);
    // the backward's by [depth gradient] as above.
    std::unique_ptr<ComputeKernel> regionFwd[2], regionBwd[2][2];
    uint32_t blocks = 1;
  };
  void buildRegionKernels(SubgroupKernels& k, uint32_t tile);
  void buildRegionBackward(SubgroupKernels& k, uint32_t tile, bool depthGrad);
  // The subgroup kernels binning `tile` x `tile` pixels, built on first use.
  // Rows of a subgroup backward block at this binning (a block never spans more than the tile).
  uint32_t backwardRows(uint32_t tile) const { return std::min(bwdRows_, tile); }
  SubgroupKernels& subgroupKernels(uint32_t tile);
  // A subgroup rasterize kernel (rasterize_*_subgroup.comp) with `rows` x `cols` pixels per invocation, `featC`
  // feature channels, over all tiles or (tileList) over the tiles a list names.
  std::unique_ptr<ComputeKernel> subgroupKernel(bool backward, uint32_t rows, uint32_t cols, uint32_t tile, uint32_t featC, bool tileList,
                                                bool depthGrad = true) const;
  // A rasterize kernel's bindings of the splats, their features and the tile lists of the last forward.
  Bindings listInputs(const ComputeKernel& k, const GpuBuffer& features) const;
  // Records a rasterize pass over all tiles, or with feature regions over the two tile lists (`region`: the kernels
  // for the list with features and the one without).
  void dispatchRasterize(const ComputeKernel& all, const std::unique_ptr<ComputeKernel>* region, const GpuBuffer& features,
                         const std::function<Bindings(const ComputeKernel&, const GpuBuffer&, const GpuBuffer&)>& bindings);
  // Gradient slots per intersection of the subgroup backward binning `tile` x `tile` (its blocks per tile); 1 otherwise.
  uint32_t backwardBlocks(uint32_t tile) const;
  // Bytes of the backward's gradient slots for `intersections` entries with `blocks` slots each.
  size_t slotBytes(size_t intersections, uint32_t blocks) const;
  // rasterize_bwd.comp with this rasterizer's batch and layout.
  std::unique_ptr<ComputeKernel> tileBackwardKernel() const;
  // The backward with one slot per intersection (the fallback when per-block slots would not fit in a buffer).
  std::unique_ptr<ComputeKernel> oneBlockBackwardKernel(uint32_t tile, bool depthGrad) const;

  VulkanContext* ctx_;
  uint32_t C_;
  bool featuresToGeometry_ = true;
  bool absMean2d_ = false;
  uint32_t fwdBatch_, bwdBatch_, numSubgroups_;
  int shDegree_ = 0;
  uint32_t preferredTile_ = gpu::TILE_SIZE;          // binning tile size (8 with the subgroup kernels, else 16)
  uint32_t binTile_ = gpu::TILE_SIZE;                // the binning of the last forward
  uint32_t fwdRows_ = 1, bwdRows_ = 1, sgCols_ = 1;  // subgroup kernel layout
  bool subgroupFwd_ = false, subgroupBwd_ = false;
  bool forceOneBlock_ = false, forceSmall_ = false;
  size_t slotLimit_ = 0;  // bytes of one slot buffer binding (maxStorageBufferRange, or RasterOptions::slotLimit)
  std::unique_ptr<SubgroupKernels> subgroupSets_[2];  // binning 8x8, 16x16
  std::unique_ptr<GpuScan> scan_;
  std::unique_ptr<GpuRadixSort> radix_;
  std::unique_ptr<TileBinning> binning_;
  std::unique_ptr<ComputeKernel> project_, projectCandidates_, cull_, expand_, compact_, rasterFwd_, rasterBwd_, accumulate_, projectBwd_,
      projectBwdIndirect_;
  size_t visible_ = 0;  // Gaussians the last forward did not cull: the first visible_ of the depth order
  // The last forward sorted a list only: the visible ones (at most half visible), or the candidates where it culled
  // first; visibleIds_ holds the listed_ of them in index order. ProjectBwd then walks the visible ones only.
  bool compacted_ = false;
  size_t listed_ = 0;
  CandidateCull candidateCull_ = CandidateCull::Auto;
  bool cpu_ = false;
  bool culledFirst_ = false;  // the last forward projected CullCandidates' candidates only
  bool mostlyCulled_ = true;  // the last forward saw at most half of its Gaussians (Auto culls first then)
  std::unique_ptr<CommandSequence> seq_;
  // Work buffers.
  GpuBuffer splats_, tileCounts_, tileCountsSmall_, totals_, depthKeys_, ids_, depthKeysB_, idsB_, offsets_, outRgbT_, outDepth_, outFeat_,
      outCount_, gradRgba_, gradDepth_, gradFeat_, slots_, grad2d_, rgbGrad_, dummy_;
  // CompactVisible: ranks (scan), the sort's keys, ids in index order; where the forward culls first, ExpandCandidates'
  // list of candidates (visibleIds_) and ProjectFwd's keys in that order (compactKeys_).
  GpuBuffer visibleRanks_, compactKeys_, visibleIds_;
  GpuBuffer cullMasks_, cullRanks_;  // CullCandidates' mask words and their scanned bit counts
  // Renders with feature regions: the tiles with features and the others, each list as its count then tile ids.
  GpuBuffer regionTiles_, colorTiles_;
  GpuBuffer loopStatus_;  // words LOOP_STATUS_FWD / _BWD: a rasterize kernel ran out of the device's loop budget
  uint32_t regionCounts_[2] = {0, 0};
  bool regionMode_ = false;
  const GpuBuffer* sortedIds_ = nullptr;  // depth-sorted Gaussian ids (ids_ or idsB_)
  const GpuBuffer* counts_ = nullptr;     // tiles touched per Gaussian at the binning of the last forward
  Camera cam_;
  gpu::RasterCamera camPush_{};  // push constants of the current phase of the last render
  size_t n_ = 0, pixels_ = 0, intersections_ = 0;
  uint32_t tilesX_ = 0, tilesY_ = 0;
  std::vector<std::pair<std::string, double>> fwdTimes_, bwdTimes_, fwdBytes_, bwdBytes_;
  // Throws where the last pass's rasterize kernel set its loop-status word (a short render on llvmpipe).
  void checkLoopStatus(uint32_t word, const char* pass) const;
};

}  // namespace splatrel
