#include "engine/train/strategy.h"

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "engine/raster/raster_layout.h"
#include "engine/train/densify.h"
#include "engine/train/mcmc.h"

namespace splatrel {

void DensifyStrategy::resetStatistics(size_t count) {
  gradAccum_.assign(count, 0.0f);
  visibleCount_.assign(count, 0);
}

void DensifyStrategy::restoreStatistics(std::vector<float> gradAccum, std::vector<uint32_t> visibleCount) {
  gradAccum_ = std::move(gradAccum);
  visibleCount_ = std::move(visibleCount);
}

namespace {

// The draws of the refinement after the step that made the step count `step` (a resumed run needs no RNG state).
std::mt19937 refineRng(const StrategyState& s) { return std::mt19937(s.opt.seed * 1000003u + uint32_t(s.step)); }

// 3DGS: Gaussians with a large mean screen-space gradient grow, the transparent and too large go, opacities are
// reset now and then.
class DefaultStrategy : public DensifyStrategy {
 public:
  void afterBackward(const StrategyState& s, const SplatRasterizer& raster, const Camera& cam, GaussianModel&) override {
    if (!RefineSchedule::of(s.opt).gathers(s.step)) return;
    // Screen-space gradient norms, in NDC units as in 3DGS (pixels x size / 2).
    std::vector<uint32_t> seen;
    std::vector<glm::vec2> g2;
    raster.readMean2dGrads(s.opt.absgrad, seen, g2);
    for (size_t j = 0; j < seen.size(); ++j) {
      const size_t i = seen[j];
      double gx = g2[j].x * cam.width * 0.5, gy = g2[j].y * cam.height * 0.5;
      gradAccum_[i] += float(std::sqrt(gx * gx + gy * gy));
      visibleCount_[i] += 1;
    }
  }
  bool refine(const StrategyState& s) override {
    if (!RefineSchedule::of(s.opt).refines(s.step)) return false;
    std::mt19937 rng = refineRng(s);
    densify::grow(s.model, s.adam, gradAccum_, visibleCount_, s.opt.gradThreshold, s.opt.growScale3d * s.extent, s.opt.maxGaussians, rng);
    // After the first reset the too large go too.
    const double maxScale = s.step > s.opt.resetEvery ? s.opt.pruneScale3d * s.extent : std::numeric_limits<double>::infinity();
    densify::prune(s.model, s.adam, s.opt.pruneOpacity, maxScale);
    resetStatistics(s.model.count);
    return true;
  }
  void afterRefine(const StrategyState& s) override {
    if (RefineSchedule::of(s.opt).resets(s.step)) densify::reset(s.model, s.adam, 2 * s.opt.pruneOpacity);
  }
};

// MCMC: dead Gaussians relocated onto live ones, a share more added, noise on the positions every step, L1 terms on
// opacity and scale in the loss. Its statistics stay zero (kept for the checkpoint's layout).
class McmcStrategy : public DensifyStrategy {
 public:
  void afterBackward(const StrategyState& s, const SplatRasterizer&, const Camera&, GaussianModel& grads) override {
    mcmc::addRegularization(s.model, s.opt.opacityReg, s.opt.scaleReg, grads);
  }
  bool refine(const StrategyState& s) override {
    if (!RefineSchedule::of(s.opt).refines(s.step)) return false;
    std::mt19937 rng = refineRng(s);
    mcmc::relocateDead(s.model, s.adam.moments(), float(s.opt.pruneOpacity), rng);
    mcmc::addByOpacity(s.model, s.adam.moments(), s.opt.maxGaussians, s.opt.mcmcGrowth, float(s.opt.pruneOpacity),
                       rng);  // moments grown too
    resetStatistics(s.model.count);
    return true;
  }
  void afterRefine(const StrategyState& s) override {
    std::mt19937 rng(s.opt.seed * 2246822519u + uint32_t(s.step));
    mcmc::perturbPositions(s.model, s.adam.lr(ParamGroup::Means, s.step - 1) * s.opt.mcmcNoiseLr, rng);
  }
};

}  // namespace

std::unique_ptr<DensifyStrategy> makeDensifyStrategy(const FitOptions& opt) {
  if (opt.strategy == "default") return std::make_unique<DefaultStrategy>();
  if (opt.strategy == "mcmc") return std::make_unique<McmcStrategy>();
  throw std::invalid_argument("unknown densification strategy '" + opt.strategy + "'");
}

}  // namespace splatrel
