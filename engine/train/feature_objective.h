#pragma once
// A loss on the rendered feature channels that a higher layer adds to the fit: the trainer knows only channels,
// what they mean (and their decoders) belongs to the objective.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "engine/raster/pixel_blends.h"

namespace splatrel {

// Renders per-Gaussian channels other than the model's features with the step's Gaussians and view, and
// back-propagates pixel gradients of its last render to them: for objectives whose channels are computed per step
// (a query-conditioned head gives each Gaussian a feature per query).
class ChannelRenderer {
 public:
  virtual ~ChannelRenderer() = default;
  // C values per pixel (pixel-major), `values` holding C per Gaussian, blended with the colors' weights.
  virtual std::vector<float> render(const std::vector<float>& values, uint32_t C) = 0;
  // dL/d(values), C per Gaussian, for dL/d(render) (C per pixel) of the last render.
  virtual std::vector<float> backward(const std::vector<float>& pixelGrads) = 0;
  // The Gaussians each of `pixels` blended in the step's render and their weights: channels of a few pixels as
  // weighted sums on the host, without a render (their gradients: the same weights, the geometry held fixed).
  virtual PixelBlends blends(const std::vector<uint32_t>& pixels, float minWeight) = 0;
};

// What the trainer rendered for one training view, pixel-major at the view's resolution.
struct FeatureFrame {
  const View& view;
  size_t trainIndex = 0;                 // index of the view in Dataset::train
  int step = 0;                          // the step being taken (0-based)
  const std::vector<float>& features;    // C per pixel
  const std::vector<float>& depth;       // expected camera-space depth per pixel (sum w z / alpha), 0 where alpha is 0
  const std::vector<float>& alpha;       // 1 - transmittance
  const GaussianModel* model = nullptr;  // the Gaussians rendered (their features are the channels above)
  ChannelRenderer* renderer = nullptr;   // other channels with the same Gaussians and view
  // dL/d(feature) found without the rasterizer, N x C: empty until an objective that finds some sizes it (zeros,
  // gaussianFeatureGrads) and adds in; the designs that find none leave it empty and cost nothing.
  std::vector<float>* gradGaussianFeatures = nullptr;
};

// The frame's N x C Gaussian feature gradient, sized with zeros on first use.
inline std::vector<float>& gaussianFeatureGrads(const FeatureFrame& f) {
  std::vector<float>& g = *f.gradGaussianFeatures;
  if (g.empty()) g.assign(f.model->count * f.model->featureChannels, 0.0f);
  return g;
}

class FeatureObjective {
 public:
  virtual ~FeatureObjective() = default;
  // Whether the step `step` evaluates the loss (e.g. after a warm-up of the geometry).
  virtual bool active(int step) const = 0;
  // Where the step of (view, step) will read the rendered features: one flag per SplatRasterizer::kFeatureRegion
  // square of pixels (row-major, SplatRasterizer::regionGrid of the view), or empty for everywhere. The trainer
  // asks before it renders an active step and may leave the features outside at 0.
  virtual std::vector<uint8_t> featureRegions(const View& view, size_t trainIndex, int step) const { return {}; }
  // Adds dL/d(feature) (C per pixel) of the frame into `gradFeatures`, takes a step on its own parameters and
  // returns the loss.
  virtual double step(const FeatureFrame& frame, std::vector<float>& gradFeatures) = 0;
  // Its state (parameters, optimizer moments) for checkpoints, and back.
  virtual std::string saveState() const = 0;
  virtual void loadState(const std::string& bytes, const std::string& where) = 0;
  // Writes what it needs beside the finished model (RUN/...).
  virtual void writeOutputs(const std::string& runDir) const = 0;
  // A short progress text ("rel 0.412 inst 0.031"), empty when nothing to say.
  virtual std::string progress() const { return ""; }
};

}  // namespace splatrel
