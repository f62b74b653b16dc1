#pragma once
// The Gaussians' Adam optimizer on the host: one learning rate per parameter group (3DGS's), means decayed over the
// run.
#include <array>
#include <cstdint>
#include <vector>

#include "engine/raster/gaussian_model.h"
#include "engine/raster/sh_gradients.h"

namespace splatrel {

// Learning rates per parameter group (3DGS defaults; means are scaled by the scene extent and decay).
struct LearningRates {
  double meansInit = 1.6e-4, meansFinal = 1.6e-6;  // times the scene extent, exponential decay over the run
  double shDc = 2.5e-3, shRest = 2.5e-3 / 20.0, opacity = 5e-2, scales = 5e-3, quats = 1e-3, features = 2.5e-3;
};

// Host Adam over the Gaussian parameter groups (beta 0.9 / 0.999, eps 1e-15), first and second moments per float.
class AdamOptimizer {
 public:
  AdamOptimizer(const LearningRates& lr, double extent, int totalSteps);
  // Applies one step with gradients `grads` (same layout as the model) at `step` (0-based). Groups whose bit is set
  // in `skip` (1 << group) are left alone this step, moments included: a step that computed no gradient for them.
  // With `sh`, the SH group's gradient is its rows (sh_gradients.h), expanded per Gaussian as they are used, and the
  // SH group of `grads` is not read (it may be empty).
  void step(GaussianModel& model, const GaussianModel& grads, int step, uint32_t skip = 0, const ShGradientRows* sh = nullptr);
  // Learning rate of group g at step `step`.
  double lr(ParamGroup g, int step, bool shRest = false) const;
  // Keeps the moments of Gaussians with keep[i] (densification prune).
  void compact(const GaussianModel& shape, const std::vector<uint8_t>& keep);
  // Appends zero moments for new Gaussians up to model.count.
  void grow(const GaussianModel& model);
  // Moments, for checkpoints: [group][0 = m, 1 = v].
  std::array<std::array<std::vector<float>, 2>, kParamGroups>& moments() { return m_; }
  // Resets the moments of one Gaussian's group entries (opacity reset).
  void resetGroup(ParamGroup g);
  // A frozen group keeps its values: step() leaves it (and its moments) alone.
  void freeze(ParamGroup g) { frozen_[size_t(g)] = true; }

 private:
  LearningRates lr_;
  double extent_;
  int total_;
  std::array<std::array<std::vector<float>, 2>, kParamGroups> m_;
  std::array<bool, kParamGroups> frozen_{};
};

}  // namespace splatrel
