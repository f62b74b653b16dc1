#pragma once
// The MCMC densification strategy (Kheradmand et al., "3D Gaussian Splatting as Markov Chain Monte Carlo", 2024;
// gsplat's MCMCStrategy): no cloning by gradient, no pruning, no opacity reset. Every refinement step moves the
// Gaussians that died (opacity at or below the minimum) onto live ones drawn by opacity, and adds a share more (gsplat: 5%) drawn
// the same way up to the cap; a drawn Gaussian and its copies share its opacity and scale so that together they
// render as it did (the relocation rule). Every step adds noise to the positions, large for the transparent, none
// for the opaque; the loss has L1 terms on opacity and scale. All on the host, all from the fit's seed and the step.
#include <cstdint>
#include <random>

#include "engine/io/checkpoint.h"
#include "engine/raster/gaussian_model.h"

namespace splatrel::mcmc {

// What `copies` Gaussians (the drawn one included) each take of a Gaussian of `opacity`: their opacity, and the
// factor on its scales (gsplat's compute_relocation; copies at most 51).
struct Relocation {
  float opacity = 0, scaleFactor = 1;
};
Relocation relocation(float opacity, int copies);

// Draws dead Gaussians' new places; returns how many moved. Moments of the drawn and the moved are zeroed.
size_t relocateDead(GaussianModel& m, AdamMoments& moments, float minOpacity, std::mt19937& rng);
// Adds min(cap, floor((1 + growth) n)) - n Gaussians; returns how many. New moments are zero.
size_t addByOpacity(GaussianModel& m, AdamMoments& moments, size_t cap, double growth, float minOpacity, std::mt19937& rng);
// means += Sigma (noise * scale * sigmoid(100 ((1 - opacity) - 0.995))), Sigma = R S S R^T, noise ~ N(0, 1);
// Gaussians whose gate is below 1e-6 are left alone (no draw).
void perturbPositions(GaussianModel& m, double scale, std::mt19937& rng);
// Adds the gradients of opacityWeight * mean(opacity) + scaleWeight * mean(scales) to `grads`; returns the value.
double addRegularization(const GaussianModel& m, double opacityWeight, double scaleWeight, GaussianModel& grads);

}  // namespace splatrel::mcmc
