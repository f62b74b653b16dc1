#include "engine/train/trainer.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <stdexcept>

#include "engine/io/checkpoint.h"
#include "engine/io/image_io.h"
#include "engine/io/ply_io.h"
#include "engine/optim/image_loss.h"
#include "engine/raster/sh_basis.h"
#include "engine/train/ray_seeds.h"
#include "engine/train/strategy.h"

namespace splatrel {

namespace fs = std::filesystem;

namespace {
// Mean distance to the 3 nearest neighbours, on a uniform grid of cells (exact within the searched shell).
std::vector<float> nearestNeighbourScale(const std::vector<glm::vec3>& pts) {
  std::vector<float> out(pts.size(), 0.01f);
  if (pts.size() < 4) return out;
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (auto& p : pts) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  glm::vec3 ext = glm::max(hi - lo, glm::vec3(1e-6f));
  double cell = std::cbrt(double(ext.x) * ext.y * ext.z / double(pts.size()) * 4.0);
  glm::ivec3 dims = glm::max(glm::ivec3(1), glm::ivec3(glm::ceil(ext / float(cell))));
  dims = glm::min(dims, glm::ivec3(256));
  auto cellOf = [&](const glm::vec3& p) {
    glm::ivec3 c = glm::ivec3((p - lo) / ext * glm::vec3(dims));
    return glm::clamp(c, glm::ivec3(0), dims - 1);
  };
  std::vector<std::vector<uint32_t>> grid(size_t(dims.x) * dims.y * dims.z);
  for (uint32_t i = 0; i < pts.size(); ++i) {
    glm::ivec3 c = cellOf(pts[i]);
    grid[(size_t(c.z) * dims.y + c.y) * dims.x + c.x].push_back(i);
  }
  for (size_t i = 0; i < pts.size(); ++i) {
    glm::ivec3 c = cellOf(pts[i]);
    float best[3] = {1e30f, 1e30f, 1e30f};
    for (int r = 1; r <= 3; ++r) {
      for (int dz = -r; dz <= r; ++dz)
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx) {
            if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != r && r > 1) continue;
            glm::ivec3 q = c + glm::ivec3(dx, dy, dz);
            if (glm::any(glm::lessThan(q, glm::ivec3(0))) || glm::any(glm::greaterThanEqual(q, dims))) continue;
            for (uint32_t j : grid[(size_t(q.z) * dims.y + q.y) * dims.x + q.x]) {
              if (j == i) continue;
              glm::vec3 d = pts[j] - pts[i];
              float d2 = glm::dot(d, d);
              if (d2 < best[2]) {
                best[2] = d2;
                std::sort(best, best + 3);
              }
            }
          }
      if (best[2] < 1e29f) break;
    }
    float s = 0;
    int n = 0;
    for (float b : best)
      if (b < 1e29f) {
        s += b;
        ++n;
      }
    out[i] = n ? std::sqrt(std::max(s / n, 1e-14f)) : 0.01f;
  }
  return out;
}
// The gradients' groups sized for n Gaussians (at grads.featureChannels), all but SH: the SH gradient of a step is
// kept in rows (sh_gradients.h), which Adam expands as it goes.
void shapeGradients(GaussianModel& grads, size_t n) {
  grads.count = n;
  for (int g = 0; g < kParamGroups; ++g) {
    if (ParamGroup(g) == ParamGroup::ShCoeffs) std::vector<float>().swap(grads.data[g]);
    else grads.data[g].resize(n * grads.width(ParamGroup(g)), 0.0f);
  }
}
}  // namespace

void StageProfile::add(const std::string& name, bool device, double v) {
  for (auto& st : stages)
    if (st.name == name && st.device == device) {
      st.ms += v;
      return;
    }
  stages.push_back({name, device, v});
}

double StageProfile::hostTotal() const {
  double s = 0;
  for (auto& st : stages)
    if (!st.device) s += st.ms;
  return s;
}

std::vector<float> rgbOfRgbT(const std::vector<float>& rgbt) {
  const size_t P = rgbt.size() / 4;
  std::vector<float> rgb(P * 3);
  for (size_t p = 0; p < P; ++p)
    for (int k = 0; k < 3; ++k) rgb[p * 3 + k] = rgbt[p * 4 + k];
  return rgb;
}

std::vector<float> renderRgb(SplatRasterizer& r, GaussianDeviceArrays& dev, const GaussianModel& m, const Camera& cam, int shDegree,
                             const glm::vec3& bg, std::vector<float>* alpha) {
  dev.upload(m);
  r.forward(cam, dev, m.count, shDegree, bg);
  auto rgbt = r.readRgbT();
  if (alpha) {
    alpha->resize(rgbt.size() / 4);
    for (size_t p = 0; p < alpha->size(); ++p) (*alpha)[p] = 1.0f - rgbt[p * 4 + 3];
  }
  return rgbOfRgbT(rgbt);
}

Trainer::Trainer(VulkanContext& ctx, const Dataset& data, const FitOptions& opt, const std::string& runDir, const RasterOptions& raster)
    : ctx_(&ctx), data_(&data), opt_(opt), rasterOptions_(raster), run_(runDir) {
  if (data.train.empty()) throw std::runtime_error(data.root + ": no training views");
  validate(opt);
  RasterOptions stepRaster = raster;  // the rasterizers of the steps: what densification reads
  stepRaster.absMean2dGrad = opt.absgrad;
  raster_ = std::make_unique<SplatRasterizer>(ctx, opt.featureChannels, RasterKernels::Auto, opt.featuresMoveGeometry, stepRaster);
  // Steps without a feature loss (the warm-up of the fields) render no channels: their gradients would be zero.
  if (opt.featureChannels > 0) colorRaster_ = std::make_unique<SplatRasterizer>(ctx, 0u, RasterKernels::Auto, false, stepRaster);
  dparams_ = std::make_unique<GaussianDeviceArrays>(ctx, "param.");
  dgrads_ = std::make_unique<GaussianDeviceArrays>(ctx, "grad.");
  adam_ = std::make_unique<AdamOptimizer>(opt.lr, data.extent, opt.steps);
  strategy_ = makeDensifyStrategy(opt);
  if (opt.learnBackground)
    for (const View& v : data.train)
      if (std::any_of(v.alpha.begin(), v.alpha.end(), [](uint8_t a) { return a < 255; }))
        throw std::runtime_error(
            "--learn-background: the images have see-through pixels (alpha), so their background is --background's color, not one to learn "
            "(use --background or --random-background)");
  if (opt.freezeGeometry)
    for (int g = 0; g < kParamGroups; ++g)
      if (ParamGroup(g) != ParamGroup::Features) adam_->freeze(ParamGroup(g));
  initialize();
  auto add = [&](auto module) {
    auto* typed = module.get();
    modules_.push_back(std::move(module));
    return typed;
  };
  if (opt.filter3d) filter3d_ = add(std::make_unique<Filter3dModule>(model_, data.train));
  if (opt.learnBackground) background_ = add(std::make_unique<BackgroundModule>(opt));
  if (opt.appearance == "affine") appearance_ = add(std::make_unique<AppearanceModule>(data.train.size(), opt));
  fs::create_directories(run_);  // after everything that can refuse the options or the initial PLY
}

Trainer::~Trainer() = default;

void Trainer::initialize() {
  if (!opt_.initPly.empty()) {  // a trained splat: its Gaussians as they are, fresh random features
    int degree = 0;
    model_ = readGaussianPly(opt_.initPly, &degree);
    if (model_.count > opt_.maxGaussians)
      throw std::runtime_error(opt_.initPly + ": " + std::to_string(model_.count) + " Gaussians, more than --max-gaussians " +
                               std::to_string(opt_.maxGaussians));
    model_.featureChannels = opt_.featureChannels;
    model_.group(ParamGroup::Features).assign(model_.count * model_.featureChannels, 0.0f);
    std::mt19937 rng(opt_.seed);
    std::normal_distribution<float> nd(0.0f, 0.1f);
    for (auto& f : model_.group(ParamGroup::Features)) f = nd(rng);
    grads_ = GaussianModel{};  // shaped by each step
    strategy_->resetStatistics(model_.count);
    step_ = 0;
    return;
  }
  std::mt19937 rng(opt_.seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  bool usePoints = opt_.init == "points" || (opt_.init == "auto" && !data_->points.empty());
  if (opt_.init == "points" && data_->points.empty())
    throw std::runtime_error(data_->root + ": --init points but the dataset has no point cloud");
  std::vector<glm::vec3> pts, cols;
  size_t cloudPoints = std::numeric_limits<size_t>::max();  // the points before the ray seeds
  if (usePoints) {
    pts = data_->points;
    cols = data_->pointColors;
    if (pts.size() > opt_.maxGaussians) {  // keep an even subsample under the cap
      std::vector<glm::vec3> p2, c2;
      for (size_t i = 0; i < opt_.maxGaussians; ++i) {
        size_t j = i * pts.size() / opt_.maxGaussians;
        p2.push_back(pts[j]);
        c2.push_back(cols[j]);
      }
      pts.swap(p2);
      cols.swap(c2);
    }
    cloudPoints = pts.size();
    const RaySeeds seeds = raySeeds(*data_, std::min(opt_.initRays, opt_.maxGaussians - pts.size()), opt_.seed);
    raySeedsKept_ = seeds.points.size();
    raySeedsTried_ = seeds.tried;
    pts.insert(pts.end(), seeds.points.begin(), seeds.points.end());
    cols.insert(cols.end(), seeds.colors.begin(), seeds.colors.end());
  } else {
    if (opt_.initRays > 0)
      throw std::runtime_error(data_->root + ": --init-rays needs the dataset's point cloud (their depths come from it)");
    // Random points in a cube around the cameras' look-at region: 3DGS uses [-1.3, 1.3]^3 for the synthetic scenes.
    size_t n = std::min(opt_.initPoints, opt_.maxGaussians);
    // A quarter of the camera extent: 1.3 for the NeRF-synthetic scenes (extent 5.2), as in 3DGS.
    float half = 0.25f * data_->extent;
    glm::vec3 c = data_->lookAt;
    for (size_t i = 0; i < n; ++i) {
      pts.push_back(c + glm::vec3(u(rng) * 2 - 1, u(rng) * 2 - 1, u(rng) * 2 - 1) * half);
      cols.push_back(glm::vec3(u(rng), u(rng), u(rng)));
    }
  }
  std::vector<float> scale = nearestNeighbourScale(pts);
  // MCMC starts small and half opaque (gsplat's MCMC configuration: init_scale 0.1, init_opa 0.5).
  const bool mcmc = opt_.strategy == "mcmc";
  model_ = GaussianModel();
  model_.featureChannels = opt_.featureChannels;
  model_.resize(pts.size());
  for (size_t i = 0; i < pts.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      model_.group(ParamGroup::Means)[3 * i + k] = pts[i][k];
      model_.group(ParamGroup::LogScales)[3 * i + k] = std::log(scale[i] * (mcmc ? 0.1f : 1.0f));
      model_.group(ParamGroup::ShCoeffs)[i * 48 + k] = float((cols[i][k] - 0.5) / ShConstants::C0);
    }
    model_.group(ParamGroup::Quats)[4 * i] = 1.0f;
    // Ray seeds start faint whatever the strategy: one the other views do not confirm fades and is relocated.
    model_.group(ParamGroup::OpacityLogits)[i] = float(logit(mcmc && i < cloudPoints ? 0.5 : 0.1));
  }
  std::normal_distribution<float> nd(0.0f, 0.1f);  // features start small and random (all zero has no gradient)
  for (auto& f : model_.group(ParamGroup::Features)) f = nd(rng);
  grads_ = GaussianModel{};  // shaped by each step
  strategy_->resetStatistics(model_.count);
  step_ = 0;
}

GaussianModel Trainer::exportModel() const { return filter3d_ ? filter3d_->baked(model_) : model_; }

glm::vec3 Trainer::backgroundForStep(int step) const {
  if (!opt_.randomBackground) return background();
  std::mt19937 rng(opt_.seed * 2654435761u + uint32_t(step) * 40503u + 17u);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const float r = u(rng), g = u(rng), b = u(rng);
  return glm::vec3(r, g, b);
}

int Trainer::activeShDegree() const {
  if (!opt_.initPly.empty()) return opt_.shDegree;  // a trained splat has its SH already
  return std::min(opt_.shDegree, step_ / std::max(1, opt_.shInterval));
}

size_t Trainer::viewForStep(int step) const {
  const size_t T = data_->train.size();
  const size_t epoch = size_t(step) / T;
  std::vector<size_t> perm(T);
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 rng(opt_.seed * 7919u + uint32_t(epoch));
  std::shuffle(perm.begin(), perm.end(), rng);
  return perm[size_t(step) % T];
}

// The trainer's ChannelRenderer: the step's Gaussians with other per-Gaussian channels, one rasterizer per channel
// count and one pair of device arrays (kept for the run, so their buffers are not allocated again each step), the
// geometry uploaded with the channels.
class StepChannelRenderer : public ChannelRenderer {
 public:
  StepChannelRenderer(VulkanContext& ctx, const SplatRasterizer& stepRaster, std::map<uint32_t, std::unique_ptr<SplatRasterizer>>& rasters,
                      GaussianDeviceArrays& params, GaussianDeviceArrays& grads, const GaussianModel& model, const Camera& cam,
                      int shDegree, const glm::vec3& background, const RasterOptions& options)
      : ctx_(ctx),
        stepRaster_(stepRaster),
        rasters_(rasters),
        model_(model),
        cam_(cam),
        deg_(shDegree),
        bg_(background),
        options_(options),
        params_(params),
        grads_(grads) {}
  std::vector<float> render(const std::vector<float>& values, uint32_t C) override {
    if (C == 0 || values.size() != model_.count * C) throw std::invalid_argument("ChannelRenderer: values must hold C per Gaussian");
    auto& r = rasters_[C];
    if (!r) r = std::make_unique<SplatRasterizer>(ctx_, C, RasterKernels::Auto, false, options_);
    GaussianModel m;
    m.count = model_.count;
    m.featureChannels = C;
    for (int g = 0; g < kParamGroups; ++g) m.data[g] = ParamGroup(g) == ParamGroup::Features ? values : model_.data[g];
    params_.upload(m);
    r->forward(cam_, params_, m.count, deg_, bg_);
    raster_ = r.get();
    return r->readFeatures();
  }
  std::vector<float> backward(const std::vector<float>& pixelGrads) override {
    if (!raster_) throw std::logic_error("ChannelRenderer: backward before render");
    const uint32_t C = raster_->featureChannels();
    PixelGrads pg;
    pg.rgba.assign(size_t(cam_.width) * cam_.height * 4, 0.0f);
    pg.features = pixelGrads;
    raster_->backward(params_, pg, grads_);
    return grads_[ParamGroup::Features].downloadVector<float>(model_.count * C);  // only the channels' gradients
  }
  PixelBlends blends(const std::vector<uint32_t>& pixels, float minWeight) override {
    return stepRaster_.readPixelBlends(pixels, minWeight);
  }

 private:
  VulkanContext& ctx_;
  const SplatRasterizer& stepRaster_;
  std::map<uint32_t, std::unique_ptr<SplatRasterizer>>& rasters_;
  const GaussianModel& model_;
  Camera cam_;
  int deg_;
  glm::vec3 bg_;
  RasterOptions options_;
  GaussianDeviceArrays &params_, &grads_;
  SplatRasterizer* raster_ = nullptr;
};

double Trainer::stepOnce(size_t viewIndex) {
  using clock = std::chrono::steady_clock;
  auto mark = clock::now();
  auto lap = [&](const char* name) {  // host wall time since the previous lap
    auto now = clock::now();
    profile_.add(name, false, std::chrono::duration<double, std::milli>(now - mark).count());
    mark = now;
  };
  auto device = [&](const std::vector<std::pair<std::string, double>>& times) {
    for (auto& [n, t] : times) profile_.add(n, true, t);
  };
  const View& v = data_->train[viewIndex];
  const Camera& cam = v.camera;
  const int deg = activeShDegree();
  for (auto& m : modules_) m->beforeRender(model_);
  dparams_->upload(model_);
  lap("upload");
  const bool fieldStep = objective_ && model_.featureChannels > 0 && objective_->active(step_);
  SplatRasterizer& raster = fieldStep || !colorRaster_ ? *raster_ : *colorRaster_;
  const std::vector<uint8_t> regions = fieldStep ? objective_->featureRegions(v, viewIndex, step_) : std::vector<uint8_t>{};
  const glm::vec3 bg = backgroundForStep(step_);
  raster.forward(cam, *dparams_, model_.count, deg, bg, regions.empty() ? nullptr : &regions);
  lap("forward");
  device(raster.forwardTimes());
  std::vector<float> rgbt = raster.readRgbT();
  std::vector<float> rgb = rgbOfRgbT(rgbt);
  const size_t P = size_t(cam.width) * cam.height;
  lap("readback");
  PixelGrads pg;
  if (fieldStep) {
    featureStep(viewIndex, raster, rgbt, deg, bg, pg);
    lap("fields");
  }
  std::vector<float> grad;
  const LossValue lv = photometricStep(viewIndex, rgb, rgbt, bg, grad);
  pg.rgba.assign(P * 4, 0.0f);
  for (size_t p = 0; p < P; ++p)
    for (int k = 0; k < 3; ++k) pg.rgba[p * 4 + k] = grad[p * 3 + k];
  lap("loss");
  raster.backward(*dparams_, pg, *dgrads_);
  lap("backward");
  device(raster.backwardTimes());
  // The color-only rasterizer has no feature gradients: the features get zeros (Adam leaves them where they are
  // while their moments are zero, as in a warm-up).
  grads_.featureChannels = raster.featureChannels();
  shapeGradients(grads_, model_.count);
  raster.downloadGrads(*dgrads_, model_, grads_, shGrads_);
  for (auto m = modules_.rbegin(); m != modules_.rend(); ++m) (*m)->afterGradients(model_, grads_);
  if (grads_.featureChannels != model_.featureChannels) {
    grads_.featureChannels = model_.featureChannels;
    grads_.group(ParamGroup::Features).assign(model_.count * model_.featureChannels, 0.0f);
  } else if (fieldStep && gaussianFeatureGrads_.size() == grads_.group(ParamGroup::Features).size()) {
    auto& gf = grads_.group(ParamGroup::Features);
    for (size_t i = 0; i < gf.size(); ++i) gf[i] += gaussianFeatureGrads_[i];
  }
  strategy_->afterBackward(strategyState(), raster, cam, grads_);
  lap("grad_readback");
  // The color-only steps computed no feature gradient: the features keep still (no momentum drift between the
  // steps of a feature loss that runs every few steps).
  adam_->step(model_, grads_, step_, &raster == colorRaster_.get() ? 1u << int(ParamGroup::Features) : 0u, &shGrads_);
  lap("adam");
  lastLoss_ = lv.loss;
  lastPsnr_ = lv.psnr();
  ++step_;
  densify();
  for (auto& m : modules_) m->afterStep(model_, step_);
  lap("densify");
  ++profile_.steps;
  return lv.loss;
}

void Trainer::featureStep(size_t viewIndex, SplatRasterizer& raster, const std::vector<float>& rgbt, int deg, const glm::vec3& bg,
                          PixelGrads& pg) {
  const View& v = data_->train[viewIndex];
  const Camera& cam = v.camera;
  const size_t P = size_t(cam.width) * cam.height;
  std::vector<float> feats = raster.readFeatures(), depth = raster.readDepth(), alpha(P);
  for (size_t p = 0; p < P; ++p) {
    alpha[p] = 1.0f - rgbt[p * 4 + 3];
    depth[p] = alpha[p] > 1e-4f ? depth[p] / alpha[p] : 0.0f;
  }
  pg.features.assign(P * model_.featureChannels, 0.0f);
  if (!channelParams_) {
    channelParams_ = std::make_unique<GaussianDeviceArrays>(*ctx_, "channels.p.");
    channelGrads_ = std::make_unique<GaussianDeviceArrays>(*ctx_, "channels.g.");
  }
  StepChannelRenderer channels(*ctx_, raster, channelRasters_, *channelParams_, *channelGrads_, model_, cam, deg, bg, rasterOptions_);
  gaussianFeatureGrads_.clear();  // sized by an objective that writes it
  lastFieldLoss_ =
      objective_->step(FeatureFrame{v, viewIndex, step_, feats, depth, alpha, &model_, &channels, &gaussianFeatureGrads_}, pg.features);
  if (!std::isfinite(lastFieldLoss_))
    throw std::runtime_error("feature loss became " + std::to_string(lastFieldLoss_) + " at step " + std::to_string(step_));
}

LossValue Trainer::photometricStep(size_t viewIndex, const std::vector<float>& rgb, const std::vector<float>& rgbt, const glm::vec3& bg,
                                   std::vector<float>& grad) {
  const View& v = data_->train[viewIndex];
  const size_t P = size_t(v.camera.width) * v.camera.height;
  // Over another background than the dataset's, an image with alpha shows that background where it is see-through
  // (an opaque photo is its own target whatever the background).
  const std::vector<float>* target = &v.rgb.pixels;
  std::vector<float> retargeted;
  // (--learn-background keeps the alpha only to refuse see-through images: all opaque, nothing to retarget.)
  if (bg != opt_.background && !v.alpha.empty() && !opt_.learnBackground) {
    retargeted = v.rgb.pixels;
    for (size_t p = 0; p < P; ++p)
      for (int k = 0; k < 3; ++k) retargeted[p * 3 + k] += (1.0f - v.alpha[p] / 255.0f) * (bg[k] - opt_.background[k]);
    target = &retargeted;
  }
  std::vector<float> shown = rgb;
  for (auto& m : modules_) m->colorsForLoss(viewIndex, shown);
  const LossValue lv = photometricLoss(shown, *target, v.camera.width, v.camera.height, opt_.ssimLambda, &grad, &ssimScratch_);
  if (!std::isfinite(lv.loss)) throw std::runtime_error("loss became " + std::to_string(lv.loss) + " at step " + std::to_string(step_));
  for (auto m = modules_.rbegin(); m != modules_.rend(); ++m) (*m)->backwardColors(viewIndex, rgb, rgbt, grad);
  return lv;
}

StrategyState Trainer::strategyState() { return StrategyState{model_, *adam_, opt_, data_->extent, step_}; }

void Trainer::densify() {
  const bool changed = strategy_->refine(strategyState());
  for (auto& m : modules_) m->afterRefine(model_, changed);
  strategy_->afterRefine(strategyState());
}

void Trainer::writeProfile() const {
  nlohmann::json st = nlohmann::json::array();
  const double n = std::max(1, profile_.steps);
  for (auto& s : profile_.stages)
    st.push_back({{"stage", s.name}, {"clock", s.device ? "device" : "host"}, {"ms_per_step", s.ms / n}, {"total_s", s.ms / 1000}});
  nlohmann::json j{{"steps", profile_.steps}, {"ms_per_step", profile_.hostTotal() / n}, {"stages", st}};
  writeFileAtomic((fs::path(run_) / "profile.json").string(), j.dump(2) + "\n");
}

void Trainer::saveCheckpoint() const {
  CheckpointSections sections;
  if (objective_) sections.objective = objective_->saveState();
  for (auto& m : modules_) m->save(sections);
  writeCheckpoint((fs::path(run_) / "checkpoint.bin").string(), step_, model_, const_cast<AdamOptimizer&>(*adam_).moments(),
                  strategy_->gradAccum(), strategy_->visibleCount(), sections);
}

bool Trainer::resume() {
  const std::string path = (fs::path(run_) / "checkpoint.bin").string();
  if (!fs::exists(path)) return false;
  Checkpoint c = readCheckpoint(path);
  if (c.model.featureChannels != opt_.featureChannels)
    throw std::runtime_error(path + ": checkpoint has " + std::to_string(c.model.featureChannels) + " feature channels, the run asks for " +
                             std::to_string(opt_.featureChannels));
  if (c.model.count > opt_.maxGaussians)
    throw std::runtime_error(path + ": " + std::to_string(c.model.count) + " Gaussians, more than --max-gaussians " +
                             std::to_string(opt_.maxGaussians));
  if (objective_) objective_->loadState(c.sections.objective, path);
  else if (!c.sections.objective.empty())
    throw std::runtime_error(path + ": the checkpoint holds feature fields, the run has none (resume with the same field options)");
  for (auto& m : modules_) m->load(c.sections, path);
  refuseUnclaimedSections(c.sections, path);
  model_ = std::move(c.model);
  adam_->moments() = std::move(c.moments);
  strategy_->restoreStatistics(std::move(c.gradAccum), std::move(c.visibleCount));
  step_ = c.step;
  grads_ = GaussianModel{};  // shaped by each step
  return true;
}

void Trainer::run(const std::function<void(const FitProgress&)>& onProgress, int stopAt) {
  using clock = std::chrono::steady_clock;
  auto t0 = clock::now();
  // it/s and ETA from the steps since the previous progress line: the step time grows with the Gaussians, and a
  // mean over the run would promise too early an end.
  int lastLogStep = step_;
  auto lastLogTime = t0;
  std::ofstream log((fs::path(run_) / "progress.jsonl").string(), std::ios::app);
  const int end = stopAt >= 0 ? std::min(stopAt, opt_.steps) : opt_.steps;
  while (step_ < end) {
    auto ts = clock::now();
    stepOnce(viewForStep(step_));
    trainSeconds_ += std::chrono::duration<double>(clock::now() - ts).count();
    bool last = step_ == opt_.steps;
    if (step_ % opt_.logEvery == 0 || last) {
      FitProgress p;
      p.step = step_;
      p.steps = opt_.steps;
      p.loss = lastLoss_;
      p.psnr = lastPsnr_;
      p.gaussians = model_.count;
      p.deviceMiB = double(ctx_->allocatedBytes()) / double(1 << 20);
      if (objective_) p.fields = objective_->progress();
      const auto now = clock::now();
      const double el = std::chrono::duration<double>(now - t0).count();
      p.itPerSec = (step_ - lastLogStep) / std::max(1e-9, std::chrono::duration<double>(now - lastLogTime).count());
      p.etaSec = (opt_.steps - step_) / std::max(1e-9, p.itPerSec);
      lastLogStep = step_;
      lastLogTime = now;
      if (onProgress) onProgress(p);
      log << nlohmann::json{{"step", p.step},
                            {"loss", p.loss},
                            {"psnr", p.psnr},
                            {"gaussians", p.gaussians},
                            {"device_mib", p.deviceMiB},
                            {"it_per_s", p.itPerSec},
                            {"elapsed_s", el}}
                 .dump()
          << "\n";
      log.flush();
    }
    if (opt_.checkpointEvery > 0 && (step_ % opt_.checkpointEvery == 0 || last)) saveCheckpoint();
  }
  writeProfile();
  if (step_ < opt_.steps) return;
  writeGaussianPly((fs::path(run_) / "point_cloud.ply").string(), exportModel(), opt_.shDegree);
  if (objective_) objective_->writeOutputs(run_);
}

}  // namespace splatrel
