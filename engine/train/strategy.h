#pragma once
// Densification strategies as objects (gsplat's shape): each owns the statistics it refines by (saved in
// checkpoints) and the trainer calls its hooks around a step: after the backward (gather statistics, add
// regularization gradients), then after Adam its refinement, the step modules' afterRefine (the 3D filter sized
// again where the Gaussians changed), and what follows every refinement check (opacity resets, position noise). DefaultStrategy: 3DGS's clone,
// split, prune and reset (engine/train/densify.h); McmcStrategy: relocation, growth by opacity, noise and the L1
// terms (engine/train/mcmc.h). Each draws from the fit's seed and the step only.
#include <cstdint>
#include <memory>
#include <vector>

#include "engine/optim/adam.h"
#include "engine/raster/camera.h"
#include "engine/raster/gaussian_model.h"
#include "engine/raster/splat_rasterizer.h"
#include "engine/train/fit_options.h"

namespace splatrel {

// What a hook works on: the fit's Gaussians and optimizer, its options, the scene's extent, the step count.
struct StrategyState {
  GaussianModel& model;
  AdamOptimizer& adam;
  const FitOptions& opt;
  double extent;
  int step;  // after the backward: the step being taken (0-based); after Adam: the steps done
};

class DensifyStrategy {
 public:
  virtual ~DensifyStrategy() = default;
  // The statistics sized for `count` Gaussians, zero (a start, a refinement).
  void resetStatistics(size_t count);
  // After the backward of the step on `cam` (its gradients read back into `grads`).
  virtual void afterBackward(const StrategyState& s, const SplatRasterizer& raster, const Camera& cam, GaussianModel& grads) = 0;
  // After Adam: densify / prune / relocate where the schedule says; true when the Gaussians changed.
  virtual bool refine(const StrategyState& s) = 0;
  // After refine and the step modules' afterRefine: what runs on every step (resets, noise).
  virtual void afterRefine(const StrategyState& s) = 0;
  // The statistics, for checkpoints.
  const std::vector<float>& gradAccum() const { return gradAccum_; }
  const std::vector<uint32_t>& visibleCount() const { return visibleCount_; }
  void restoreStatistics(std::vector<float> gradAccum, std::vector<uint32_t> visibleCount);

 protected:
  std::vector<float> gradAccum_;        // per Gaussian: the summed norms of its screen-space mean gradient
  std::vector<uint32_t> visibleCount_;  // the steps it was visible in
};

// The strategy named by FitOptions::strategy ("default" or "mcmc").
std::unique_ptr<DensifyStrategy> makeDensifyStrategy(const FitOptions& opt);

}  // namespace splatrel
