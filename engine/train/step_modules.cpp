#include "engine/train/step_modules.h"

#include <stdexcept>
#include <utility>

#include "engine/train/filter3d.h"

namespace splatrel {

Filter3dModule::Filter3dModule(const GaussianModel& model, const std::vector<View>& views)
    : views_(&views), sizes_(filter3d::sizes(model, views)) {}

void Filter3dModule::beforeRender(GaussianModel& model) {
  swapped_ = !sizes_.empty();
  if (!swapped_) return;
  filter3d::apply(model, sizes_, filteredScales_, filteredLogits_);
  std::swap(model.group(ParamGroup::LogScales), filteredScales_);
  std::swap(model.group(ParamGroup::OpacityLogits), filteredLogits_);
}

void Filter3dModule::afterGradients(GaussianModel& model, GaussianModel& grads) {
  if (!swapped_) return;
  std::swap(model.group(ParamGroup::LogScales), filteredScales_);
  std::swap(model.group(ParamGroup::OpacityLogits), filteredLogits_);
  filter3d::backward(model, sizes_, filteredLogits_, grads);
  swapped_ = false;
}

void Filter3dModule::afterRefine(const GaussianModel& model, bool changed) {
  if (changed) sizes_ = filter3d::sizes(model, *views_);
}

void Filter3dModule::load(CheckpointSections& s, const std::string& path) {
  if (s.filter3d.empty()) throw std::runtime_error(path + ": the checkpoint has no 3D filter, the run asks for --filter-3d");
  sizes_ = std::move(s.filter3d);
  s.filter3d.clear();
}

GaussianModel Filter3dModule::baked(const GaussianModel& raw) const { return sizes_.empty() ? raw : filter3d::baked(raw, sizes_); }

void BackgroundModule::backwardColors(size_t, const std::vector<float>&, const std::vector<float>& rgbt, std::vector<float>& grad) {
  background_.step(LearnedBackground::gradient(grad, rgbt));
}

void BackgroundModule::load(CheckpointSections& s, const std::string& path) {
  if (s.background.empty())
    throw std::runtime_error(path + ": the checkpoint has no learned background, the run asks for --learn-background");
  background_.load(s.background, path);
  s.background.clear();
}

AppearanceModule::AppearanceModule(size_t views, const FitOptions& opt)
    : transforms_(views, opt.appearanceLr, opt.appearanceIdentity),
      recenter_(opt.appearanceRecenter),
      refineEvery_(opt.refineEvery),
      steps_(opt.steps) {}

void AppearanceModule::backwardColors(size_t view, const std::vector<float>& rendered, const std::vector<float>&,
                                      std::vector<float>& grad) {
  grad = transforms_.step(view, rendered, grad);
}

void AppearanceModule::afterStep(GaussianModel& model, int step) {
  if (recenter_ && (step % refineEvery_ == 0 || step == steps_)) transforms_.recenter(model);
}

void AppearanceModule::load(CheckpointSections& s, const std::string& path) {
  if (s.appearance.empty())
    throw std::runtime_error(path + ": the checkpoint has no appearance transforms, the run asks for --appearance affine");
  transforms_.load(s.appearance, path);
  s.appearance.clear();
}

void refuseUnclaimedSections(const CheckpointSections& s, const std::string& path) {
  if (!s.appearance.empty())
    throw std::runtime_error(path + ": the checkpoint holds appearance transforms, the run has none (resume with the same --appearance)");
  if (!s.filter3d.empty())
    throw std::runtime_error(path + ": the checkpoint holds a 3D filter, the run has none (resume with --filter-3d)");
  if (!s.background.empty())
    throw std::runtime_error(path + ": the checkpoint holds a learned background, the run has none (resume with --learn-background)");
}

}  // namespace splatrel
