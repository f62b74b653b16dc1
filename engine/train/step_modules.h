#pragma once
// The optional parts of a fit step as modules the trainer composes, each hooked where it acts (gsplat's shape):
// the 3D smoothing filter (--filter-3d), the learned background (--learn-background) and the per-view appearance
// transforms (--appearance affine). Each owns its options, its state and its checkpoint section.
#include <glm/glm.hpp>

#include <memory>
#include <string>
#include <vector>

#include "engine/io/checkpoint.h"
#include "engine/io/dataset.h"
#include "engine/optim/appearance.h"
#include "engine/optim/learned_background.h"
#include "engine/raster/gaussian_model.h"
#include "engine/train/fit_options.h"

namespace splatrel {

// The hooks of one step, in the order the trainer calls them. Modules are kept in the order of the forward
// pipeline (the Gaussians, the compositing over the background, the colors the loss compares); hooks on the way
// back run in reverse.
class StepModule {
 public:
  virtual ~StepModule() = default;
  // Before the upload: the parameters the step renders (the filter puts its filtered scales and opacities in).
  virtual void beforeRender(GaussianModel&) {}
  // The colors the photometric loss compares, from the rendered ones of training view `view`.
  virtual void colorsForLoss(size_t /*view*/, std::vector<float>& /*colors*/) {}
  // `grad`: the loss's gradient with respect to the colors this module put out -> with respect to those it took
  // in; `rendered` the rasterizer's colors, `rgbt` its rgb + T. A module with parameters steps them here.
  virtual void backwardColors(size_t /*view*/, const std::vector<float>& /*rendered*/, const std::vector<float>& /*rgbt*/,
                              std::vector<float>& /*grad*/) {}
  // After the gradients are read back: the raw parameters back in place, their gradients chained through.
  virtual void afterGradients(GaussianModel& /*model*/, GaussianModel& /*grads*/) {}
  // After the strategy's refinement, before its per-step hook; `changed`: it added, removed or moved Gaussians.
  virtual void afterRefine(const GaussianModel& /*model*/, bool /*changed*/) {}
  // At the end of step `step` (counted from 1), after the refinement.
  virtual void afterStep(GaussianModel& /*model*/, int /*step*/) {}
  // The module's checkpoint section; load() takes it out of `s` (what is left no module of the run claimed) and
  // throws naming `path` when the checkpoint has none.
  virtual void save(CheckpointSections& s) const = 0;
  virtual void load(CheckpointSections& s, const std::string& path) = 0;
};

// --filter-3d (engine/train/filter3d.h): the step renders the filtered model; sized again after each refinement.
class Filter3dModule : public StepModule {
 public:
  Filter3dModule(const GaussianModel& model, const std::vector<View>& views);
  void beforeRender(GaussianModel& model) override;
  void afterGradients(GaussianModel& model, GaussianModel& grads) override;
  void afterRefine(const GaussianModel& model, bool changed) override;
  void save(CheckpointSections& s) const override { s.filter3d = sizes_; }
  void load(CheckpointSections& s, const std::string& path) override;
  // `raw` with the filter baked in (what RUN/point_cloud.ply holds).
  GaussianModel baked(const GaussianModel& raw) const;

 private:
  const std::vector<View>* views_;
  std::vector<float> sizes_, filteredScales_, filteredLogits_;  // sizes per Gaussian; the step's filtered groups
  bool swapped_ = false;
};

// --learn-background: the color the renders composite over, stepped by dL/dbg.
class BackgroundModule : public StepModule {
 public:
  explicit BackgroundModule(const FitOptions& opt) : background_(opt.background, opt.backgroundLr) {}
  void backwardColors(size_t view, const std::vector<float>& rendered, const std::vector<float>& rgbt, std::vector<float>& grad) override;
  void save(CheckpointSections& s) const override { s.background = background_.save(); }
  void load(CheckpointSections& s, const std::string& path) override;
  glm::vec3 color() const { return background_.color(); }

 private:
  LearnedBackground background_;
};

// --appearance affine: the loss compares each view's colors through its transform; the transforms' common part
// moves into the colors every refinement interval and at the end (--appearance-recenter).
class AppearanceModule : public StepModule {
 public:
  AppearanceModule(size_t views, const FitOptions& opt);
  void colorsForLoss(size_t view, std::vector<float>& colors) override { colors = transforms_.apply(view, colors); }
  void backwardColors(size_t view, const std::vector<float>& rendered, const std::vector<float>& rgbt, std::vector<float>& grad) override;
  void afterStep(GaussianModel& model, int step) override;
  void save(CheckpointSections& s) const override { s.appearance = transforms_.save(); }
  void load(CheckpointSections& s, const std::string& path) override;
  const ViewAppearance& transforms() const { return transforms_; }

 private:
  ViewAppearance transforms_;
  bool recenter_;
  int refineEvery_, steps_;
};

// Throws naming `path` when `s` holds a section no module of the run took (the run lacks the option it was written
// with). The objective's section is the trainer's to check.
void refuseUnclaimedSections(const CheckpointSections& s, const std::string& path);

}  // namespace splatrel
