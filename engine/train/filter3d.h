#pragma once
// Mip-splatting's 3D smoothing filter (Yu et al., "Mip-Splatting: Alias-free 3D Gaussian Splatting", CVPR 2024):
// every Gaussian is convolved with an isotropic Gaussian as wide as the finest pixel any training camera sees it
// with, so nothing gets thinner than the training images could show, and views at other resolutions or distances
// do not alias. The filter is view-independent: the filtered Gaussian is a plain Gaussian (scales sqrt(s^2 + f^2),
// opacity times sqrt(det S^2 / det(S^2 + f^2 I))), so the trainer renders the filtered model with the unchanged
// rasterizer, chains the gradients back to the raw parameters on the host, and writes the filtered model to the PLY,
// which standard viewers then show as it trained.
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"

namespace splatrel::filter3d {

// Filter size (standard deviation, world units) per Gaussian: sqrt(0.2) x depth / focal at the nearest training
// camera whose frustum (with a 15% margin) holds it; Gaussians no camera sees take the largest size found.
std::vector<float> sizes(const GaussianModel& m, const std::vector<View>& views);

// The filtered log-scales and opacity logits of `raw` (the other groups are the raw ones).
void apply(const GaussianModel& raw, const std::vector<float>& size, std::vector<float>& logScales, std::vector<float>& opacityLogits);
// Chains gradients with respect to the filtered log-scales and opacity logits (in `grads`) back to the raw ones,
// in place. `filteredLogits` are what apply() gave.
void backward(const GaussianModel& raw, const std::vector<float>& size, const std::vector<float>& filteredLogits, GaussianModel& grads);
// `raw` with the filter baked in.
GaussianModel baked(const GaussianModel& raw, const std::vector<float>& size);

}  // namespace splatrel::filter3d
