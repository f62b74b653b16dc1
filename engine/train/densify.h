#pragma once
// The default densification strategy (3DGS; gsplat's DefaultStrategy and its ops): Gaussians whose mean
// screen-space gradient passes a threshold grow (small ones are cloned, large ones split in two), the transparent
// and (after the first opacity reset) the too large are pruned, and every few thousand steps every opacity is
// capped low so that what is not needed becomes prunable. When each runs: RefineSchedule (engine/train/fit_options.h);
// the trainer gathers the gradient statistics and calls these in order grow, prune (the same step), reset.
// All on the host; the Adam moments follow the Gaussians (new ones start at zero).
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

#include "engine/optim/adam.h"
#include "engine/raster/gaussian_model.h"

namespace splatrel::densify {

// Clones or splits every Gaussian i whose mean gradient gradAccum[i] / visibleCount[i] (0 if never visible) is
// above `gradThreshold`; with more candidates than `cap` leaves room for, those with the largest gradients (ties by
// index). Clone: a copy. Split (largest scale above `splitScale`): both halves drawn from the Gaussian (normal
// offsets along its axes, from `rng`), scales / 1.6. Returns how many Gaussians were added.
size_t grow(GaussianModel& m, AdamOptimizer& adam, const std::vector<float>& gradAccum, const std::vector<uint32_t>& visibleCount,
            double gradThreshold, double splitScale, size_t cap, std::mt19937& rng);
// Removes the Gaussians below `minOpacity` and those whose largest scale is above `maxScale` (infinity: no size
// bound), but never all of them. Returns how many were removed.
size_t prune(GaussianModel& m, AdamOptimizer& adam, double minOpacity, double maxScale);
// Caps every opacity at `maxOpacity` and zeroes the opacity moments (the opacity reset).
void reset(GaussianModel& m, AdamOptimizer& adam, double maxOpacity);

}  // namespace splatrel::densify
