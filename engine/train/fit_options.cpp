#include "engine/train/fit_options.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

namespace splatrel {

using options::choice;
using options::color;
using options::number;

void validate(const FitOptions& o) {
  FitOptions copy = o;
  for (const auto& opt : fitOptionTable()) {
    try {
      opt.load(copy, opt.get(o));  // the range of every option, as the flags and the config check it
    } catch (const std::exception& e) {
      throw std::runtime_error(std::string("fit option ") + e.what() + " (flag " + opt.flag + ")");
    }
  }
  if (o.freezeGeometry && o.initPly.empty()) throw std::runtime_error("--freeze-geometry needs --init-ply FILE (the splat to keep)");
  if (o.freezeGeometry && o.filter3d) throw std::runtime_error("--freeze-geometry keeps the splat as it is: --filter-3d would change it");
  if (o.learnBackground && o.randomBackground)
    throw std::runtime_error("--learn-background learns one color: not with --random-background");
  if (o.absgrad && o.strategy != "default")
    throw std::runtime_error("--absgrad chooses what the default strategy densifies: not with --strategy " + o.strategy);
  if (o.freezeGeometry && o.strategy == "mcmc")
    throw std::runtime_error("--freeze-geometry keeps the splat as it is: --strategy mcmc would move it");
  if (!o.initPly.empty() && !std::filesystem::is_regular_file(o.initPly))
    throw std::runtime_error("--init-ply " + o.initPly + ": not found");
}

const options::Table<FitOptions>& fitOptionTable() {
  using F = FitOptions;
  static const options::Table<F> table = [] {
    options::Table<F> t = {
        choice("--preset", "preset", &F::preset, {"auto", "capture", "classic"},
               "defaults by data: capture (photos: mcmc, learned background; auto picks it for images without alpha) or classic"),
        number("--steps", "steps", &F::steps, 1, 10000000, "N", "optimization steps"),
        number("--seed", "seed", &F::seed, 0, 4294967295.0, "S", "random seed; same seed + same device = same bits"),
        number("--max-gaussians", "max_gaussians", &F::maxGaussians, 1, 100000000, "N", "hard cap on the number of Gaussians"),
        choice("--init", "init", &F::init, {"auto", "random", "points"}, "initialization (auto: the dataset's point cloud if it has one)"),
        number("--init-points", "init_points", &F::initPoints, 1, 100000000, "N", "random initialization count"),
        number("--init-rays", "init_rays", &F::initRays, 0, 100000000, "N",
               "beside the point cloud, N points on training rays with their pixel's color, at depths the view sees the cloud"),
        options::text("--init-ply", "init_ply", &F::initPly, "FILE", "start from a 3DGS PLY (e.g. one made elsewhere) instead of --init"),
        options::flag("--freeze-geometry", "freeze_geometry", &F::freezeGeometry,
                      "with --init-ply: train only the feature channels; the splat stays as it is (no densification)"),
        number("--sh-degree", "sh_degree", &F::shDegree, 0, 3, "D", "final SH degree"),
        number("--sh-interval", "sh_interval", &F::shInterval, 1, 10000000, "K", "raise the SH degree every K steps"),
        number("--ssim-lambda", "ssim_lambda", &F::ssimLambda, 0, 1, "W", "weight of D-SSIM in the loss (1 - W on L1)"),
        number("--features", "features", &F::featureChannels, 0, 256, "C", "extra feature channels per Gaussian"),
        options::flag("--features-move-geometry", "features_move_geometry", &F::featuresMoveGeometry,
                      "let the feature losses move the geometry too (default: only color and depth do)"),
        color("--background", "background", &F::background, "white | black | R,G,B in [0,1]"),
        options::flag("--random-background", "random_background", &F::randomBackground,
                      "train over a random background color per step (real captures: no see-through fog of the background color)"),
        options::flag("--learn-background", "learn_background", &F::learnBackground,
                      "learn the background color from --background on (real captures: see-through regions take the color the photos need, "
                      "not white)"),
        number("--lr-background", "lr_background", &F::backgroundLr, 0, 1, "R", "learning rate of the learned background color"),
        choice("--appearance", "appearance", &F::appearance, {"none", "affine"},
               "per-view color compensation: affine (a 3x3 + offset color transform per training view, for exposure)"),
        options::flag("--filter-3d", "filter_3d", &F::filter3d,
                      "anti-aliasing: mip-splatting's 3D filter (nothing thinner than a training pixel; baked into the PLY)"),
        number("--lr-appearance", "lr_appearance", &F::appearanceLr, 0, 1, "R", "learning rate of the per-view appearance transforms"),
        number("--appearance-identity", "appearance_identity", &F::appearanceIdentity, 0, 1e6, "W",
               "pull of each appearance transform toward identity (keeps the colors in the Gaussians)"),
        options::flag("--appearance-recenter", "appearance_recenter", &F::appearanceRecenter,
                      "move the transforms' mean into the Gaussians' colors every refinement (mcmc + appearance: no color cast)"),
        choice("--strategy", "strategy", &F::strategy, {"default", "mcmc"},
               "densification: default (clone/split/prune/reset) or mcmc (relocate dead Gaussians, grow 5% up to --max-gaussians, noise)"),
        number("--mcmc-noise-lr", "mcmc_noise_lr", &F::mcmcNoiseLr, 0, 1e12, "R", "mcmc: position noise, times the position learning rate"),
        number("--mcmc-growth", "mcmc_growth", &F::mcmcGrowth, 0, 10, "G",
               "mcmc: each refinement adds this share of the Gaussians (gsplat: 0.05)"),
        number("--opacity-reg", "opacity_reg", &F::opacityReg, 0, 1e6, "W", "mcmc: weight of the mean opacity in the loss"),
        number("--scale-reg", "scale_reg", &F::scaleReg, 0, 1e6, "W", "mcmc: weight of the mean scale in the loss"),
        number("--grad-threshold", "grad_threshold", &F::gradThreshold, 1e-12, 1e6, "G",
               "densify Gaussians whose mean 2D gradient passes G"),
        options::flag(
            "--absgrad", "absgrad", &F::absgrad,
            "default strategy: the 2D gradient is the sum of each pixel's |dL/dmean2d| (gsplat's absgrad; use --grad-threshold 0.0008)"),
        number("--prune-opacity", "prune_opacity", &F::pruneOpacity, 0, 1, "A", "prune Gaussians below this opacity"),
        number("--grow-scale3d", "grow_scale3d", &F::growScale3d, 0, 1e6, "S", "clone below, split above this scale (times the extent)"),
        number("--prune-scale3d", "prune_scale3d", &F::pruneScale3d, 0, 1e6, "S",
               "prune larger Gaussians after the first reset (times the extent)"),
        number("--refine-start", "refine_start", &F::refineStart, 0, 10000000, "N", "first densification after step N"),
        number("--refine-stop", "refine_stop", &F::refineStop, 0, 10000000, "N",
               "no densification, pruning or opacity reset from step N on, nor in the last fifth of the run"),
        number("--refine-tail", "refine_tail", &F::refineTail, 0, 1, "F",
               "share of the run at its end without densification or pruning (opacity resets end a fifth before the end)"),
        number("--refine-every", "refine_every", &F::refineEvery, 1, 10000000, "K", "densify and prune every K steps"),
        number("--reset-every", "reset_every", &F::resetEvery, 1, 10000000, "K", "opacity reset every K steps"),
        number("--checkpoint-every", "checkpoint_every", &F::checkpointEvery, 0, 10000000, "K",
               "write RUN/checkpoint.bin every K steps (0: never)"),
        number("--log-every", "log_every", &F::logEvery, 1, 10000000, "K", "progress line every K steps"),
    };
    using L = LearningRates;
    options::Table<L> lr = {
        number("--lr-means", "means_init", &L::meansInit, 0, 1, "R", "position learning rate at the start (times the extent)"),
        number("--lr-means-final", "means_final", &L::meansFinal, 0, 1, "R", "position learning rate at the end (exponential decay)"),
        number("--lr-sh", "sh_dc", &L::shDc, 0, 1, "R", "learning rate of the base color"),
        number("--lr-sh-rest", "sh_rest", &L::shRest, 0, 1, "R", "learning rate of the higher SH coefficients"),
        number("--lr-opacity", "opacity", &L::opacity, 0, 10, "R", "learning rate of the opacity logits"),
        number("--lr-scales", "scales", &L::scales, 0, 1, "R", "learning rate of the log scales"),
        number("--lr-quats", "quats", &L::quats, 0, 1, "R", "learning rate of the rotations"),
        number("--lr-features", "features", &L::features, 0, 10, "R", "learning rate of the feature channels"),
    };
    for (auto& o : lr) o.key = "lr_" + o.key;
    return options::concat(t, options::lift(lr, &F::lr));
  }();
  return table;
}

const options::Table<DatasetOptions>& datasetOptionTable() {
  using D = DatasetOptions;
  static const options::Table<D> table = {
      number("--downscale", "downscale", &D::downscale, 1, 64, "F", "integer image downscale"),
      number("--test-every", "test_every", &D::testEvery, 0, 1000000, "N", "nerfstudio/COLMAP: hold out every Nth image (0 = none)"),
  };
  return table;
}

RefineSchedule RefineSchedule::of(const FitOptions& o) {
  RefineSchedule r;
  r.start = o.refineStart;
  // Frozen geometry: no refinement at all.
  r.resetEnd = o.freezeGeometry ? 0 : std::min(o.refineStop, o.steps - o.steps / 5);
  r.end = o.freezeGeometry ? 0 : std::min(o.refineStop, o.steps - int(std::floor(o.refineTail * o.steps)));
  r.every = std::max(1, o.refineEvery);
  r.resetEvery = std::max(1, o.resetEvery);
  return r;
}

}  // namespace splatrel
