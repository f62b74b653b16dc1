#pragma once
// Per-view appearance compensation: each training view's render passes through its own affine color transform
// out = A rgb + b (A 3x3 from identity, b 0) before the loss, so exposure and white-balance differences between
// the photos of a real capture land there instead of in the Gaussians' colors. Held-out views and the exported
// PLY use the Gaussians alone (identity). A small pull toward identity keeps the transforms from drifting together
// (any common transform could otherwise move out of the colors into them). Each view has its own Adam, stepped
// only when the view is trained.
#include <cstdint>
#include <string>
#include <vector>

#include "engine/optim/vector_adam.h"
#include "engine/raster/gaussian_model.h"

namespace splatrel {

class ViewAppearance {
 public:
  static constexpr int kParams = 12;  // A row-major, then b
  ViewAppearance(size_t views = 0, double lr = 0, double identityWeight = 0);
  size_t views() const { return params_.size(); }
  const std::vector<float>& params(size_t view) const { return params_[view]; }
  std::vector<float>& params(size_t view) { return params_[view]; }

  // out[p] = A rgb[p] + b for interleaved RGB.
  std::vector<float> apply(size_t view, const std::vector<float>& rgb) const;
  // Given dL/d(out), returns dL/d(rgb) and writes dL/d(params) (with the identity pull) into `gradParams`.
  std::vector<float> backward(size_t view, const std::vector<float>& rgb, const std::vector<float>& gradOut,
                              std::vector<float>& gradParams) const;
  // The identity pull's value for one view: weight * (|A - I|^2 + |b|^2).
  double penalty(size_t view) const;
  // backward() then one Adam step of the view's transform; returns dL/d(rgb).
  std::vector<float> step(size_t view, const std::vector<float>& rgb, const std::vector<float>& gradOut);

  // Moves the views' mean transform M into the Gaussians' colors: each view's transform becomes T_v M^-1 (their mean
  // the identity) and the SH coefficients take M (c -> A c + b on the view-dependent color before its clamp, so every
  // training view renders as before where the Gaussians cover it). Without it the transforms and the colors drift
  // together and the held-out views, rendered without a transform, take the drift. Returns false (and changes
  // nothing) where the mean transform is near singular.
  bool recenter(GaussianModel& model);

  // Checkpoint state: per view its parameters and Adam; `where` names the file in errors.
  std::string save() const;
  void load(const std::string& bytes, const std::string& where);

 private:
  std::vector<std::vector<float>> params_;
  std::vector<VectorAdam> adam_;
  double lr_ = 0, identityWeight_ = 0;
};

}  // namespace splatrel
