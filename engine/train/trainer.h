#pragma once
// The training loop: forward, loss, backward, Adam, densification, checkpoints and progress of one fit.
#include <glm/glm.hpp>

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/optim/adam.h"
#include "engine/optim/appearance.h"
#include "engine/optim/image_loss.h"
#include "engine/train/feature_objective.h"
#include "engine/train/fit_options.h"
#include "engine/train/step_modules.h"
#include "engine/train/strategy.h"
#include "engine/raster/gaussian_model.h"
#include "engine/raster/splat_rasterizer.h"

namespace splatrel {

// One line of progress.
struct FitProgress {
  int step = 0, steps = 0;
  double loss = 0, psnr = 0, itPerSec = 0, etaSec = 0;
  size_t gaussians = 0;
  double deviceMiB = 0;  // device memory held by the run's buffers now
  std::string fields;    // the feature objective's progress text (empty without one)
};

// Milliseconds summed per stage over the steps of a run: device stages from timestamp queries, host stages from
// the wall clock, in the order they first ran.
// Host stages cover the whole step; the device stages run inside the host stages forward and backward.
struct StageProfile {
  struct Stage {
    std::string name;
    bool device = false;
    double ms = 0;
  };
  std::vector<Stage> stages;
  int steps = 0;
  // Adds `v` ms to stage `name`.
  void add(const std::string& name, bool device, double v);
  // Sum over the host stages (the wall time of the steps).
  double hostTotal() const;
};

// The fit loop: forward on the device, loss on the host, backward on the device, host Adam, densification.
class Trainer {
 public:
  // `raster`: how its rasterizers run (benchmarks and tests; the defaults choose by device).
  Trainer(VulkanContext& ctx, const Dataset& data, const FitOptions& opt, const std::string& runDir, const RasterOptions& raster = {});
  ~Trainer();
  // A loss on the feature channels (not owned; outlives the trainer's runs). Set before resume() and run().
  void setFeatureObjective(FeatureObjective* objective) { objective_ = objective; }
  // Loads RUN/checkpoint.bin; returns false when there is none.
  bool resume();
  // Runs from the current step to opt.steps, writing checkpoints and RUN/point_cloud.ply. A stopAt below opt.steps
  // ends early without the PLY (as an interrupted run would).
  void run(const std::function<void(const FitProgress&)>& onProgress = {}, int stopAt = -1);
  // One optimization step on training view `viewIndex`; returns the loss value.
  double stepOnce(size_t viewIndex);
  // The optimized parameters (with --filter-3d: before the filter).
  const GaussianModel& model() const { return model_; }
  // --init-rays: the seeds kept and the pixels drawn for them (0 and 0 without).
  size_t raySeedsKept() const { return raySeedsKept_; }
  size_t raySeedsTried() const { return raySeedsTried_; }
  // What renders: the model with the 3D filter baked in (the model itself without it). RUN/point_cloud.ply.
  GaussianModel exportModel() const;
  int step() const { return step_; }
  int activeShDegree() const;
  // Writes RUN/checkpoint.bin atomically.
  void saveCheckpoint() const;
  // Seconds of wall time spent in steps so far.
  double trainSeconds() const { return trainSeconds_; }
  // The per-view appearance transforms (null without --appearance).
  const ViewAppearance* appearance() const { return appearance_ ? &appearance_->transforms() : nullptr; }
  // The background color the step from `step` renders over: the fit's, or with --random-background one drawn
  // from the seed and the step.
  glm::vec3 backgroundForStep(int step) const;
  // The background the model is rendered over: --background, or the learned color.
  glm::vec3 background() const { return background_ ? background_->color() : opt_.background; }
  // Per-stage time of the steps run by this process (not those before a resume).
  const StageProfile& profile() const { return profile_; }

 private:
  void initialize();
  // After a step: the strategy's refinement (engine/train/strategy.h), the modules' afterRefine, then what the
  // strategy does on every step.
  void densify();
  // The feature objective's loss on the step's render of training view `viewIndex`: its pixel gradients into
  // `pg.features`, its Gaussian ones into gaussianFeatureGrads_.
  void featureStep(size_t viewIndex, SplatRasterizer& raster, const std::vector<float>& rgbt, int deg, const glm::vec3& bg, PixelGrads& pg);
  // The photometric loss of training view `viewIndex` through the modules; `grad` its gradient with respect to the
  // rendered colors `rgb`.
  LossValue photometricStep(size_t viewIndex, const std::vector<float>& rgb, const std::vector<float>& rgbt, const glm::vec3& bg,
                            std::vector<float>& grad);
  StrategyState strategyState();
  // Writes RUN/profile.json: ms per step of each stage over the steps this process ran.
  void writeProfile() const;
  size_t viewForStep(int step) const;

  VulkanContext* ctx_;
  const Dataset* data_;
  FeatureObjective* objective_ = nullptr;
  FitOptions opt_;
  RasterOptions rasterOptions_;
  size_t raySeedsKept_ = 0, raySeedsTried_ = 0;
  std::string run_;
  GaussianModel model_, grads_;  // grads_ without its SH group: that gradient is shGrads_
  ShGradientRows shGrads_;
  std::unique_ptr<AdamOptimizer> adam_;
  std::vector<std::unique_ptr<StepModule>> modules_;  // in the forward pipeline's order (engine/train/step_modules.h)
  Filter3dModule* filter3d_ = nullptr;                // the modules by kind (null without their option)
  BackgroundModule* background_ = nullptr;
  AppearanceModule* appearance_ = nullptr;
  std::unique_ptr<SplatRasterizer> raster_, colorRaster_;                // colorRaster_: C = 0, where raster_ has channels
  std::map<uint32_t, std::unique_ptr<SplatRasterizer>> channelRasters_;  // the objective's other channels, by count
  std::unique_ptr<GaussianDeviceArrays> channelParams_, channelGrads_;
  std::vector<float> gaussianFeatureGrads_;
  std::unique_ptr<GaussianDeviceArrays> dparams_, dgrads_;
  std::unique_ptr<DensifyStrategy> strategy_;
  int step_ = 0;
  StageProfile profile_;
  SsimScratch ssimScratch_;  // the photometric loss's planes, reused every step
  double trainSeconds_ = 0, lastLoss_ = 0, lastPsnr_ = 0, lastFieldLoss_ = 0;
};

// Interleaved RGB of the rasterizer's rgb + T output (4 floats per pixel).
std::vector<float> rgbOfRgbT(const std::vector<float>& rgbt);

// Renders `cam` with the model; returns interleaved RGB (background included) and optionally alpha.
std::vector<float> renderRgb(SplatRasterizer& r, GaussianDeviceArrays& dev, const GaussianModel& m, const Camera& cam, int shDegree,
                             const glm::vec3& bg, std::vector<float>* alpha = nullptr);

}  // namespace splatrel
