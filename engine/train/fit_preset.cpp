#include "engine/train/fit_preset.h"

#include <algorithm>
#include <cstdio>

namespace splatrel {

namespace {

bool anyAlphaChannel(const Dataset& ds) {
  auto has = [](const std::vector<View>& vs) { return std::any_of(vs.begin(), vs.end(), [](const View& v) { return v.alphaChannel; }); };
  return has(ds.train) || has(ds.test);
}

std::string thousands(size_t n) {
  std::string s = std::to_string(n);
  for (int i = int(s.size()) - 3; i > 0; i -= 3) s.insert(size_t(i), ",");
  return s;
}

}  // namespace

size_t captureBudget(const Dataset& ds) {
  size_t pixels = 0;
  for (const View& v : ds.train) pixels += size_t(v.camera.width) * size_t(v.camera.height);
  const size_t perPixel = (pixels + 35) / 36, step = 10000;
  return std::clamp((perPixel + step - 1) / step * step, step, FitOptions{}.maxGaussians);
}

ResolvedPreset applyPreset(FitOptions& o, const Dataset& ds, const std::set<std::string>& given) {
  const bool alpha = anyAlphaChannel(ds);
  std::string name = o.preset, why;
  if (name == "auto") {
    name = alpha ? "classic" : "capture";
    why = (alpha ? "images with alpha, " : "opaque images, ") + ds.format;
  } else {
    why = "--preset " + name;
  }
  o.preset = name;
  if (name == "classic") return {name, "preset classic (" + why + "): the default strategy and the flags' own defaults"};
  if (o.freezeGeometry) return {name, "preset capture (" + why + "): nothing to choose, --freeze-geometry keeps the splat"};

  auto free = [&](const char* key) { return !given.count(key); };
  std::string chose;
  auto say = [&](const std::string& s) { chose += (chose.empty() ? "" : ", ") + s; };
  // --absgrad is the default strategy's; a splat from --init-ply is someone else's (MCMC would move it and the
  // budget could be below its count); a given --strategy is kept.
  if (free("strategy") && free("absgrad") && o.initPly.empty()) o.strategy = "mcmc";
  if (o.strategy == "mcmc") {
    if (free("mcmc_growth")) o.mcmcGrowth = 0.2;
    if (free("max_gaussians")) {
      o.maxGaussians = captureBudget(ds);
      say("mcmc up to " + thousands(o.maxGaussians) + " Gaussians (one per 36 training pixels)");
    } else {
      say("mcmc up to " + thousands(o.maxGaussians) + " Gaussians");
    }
    char g[32];
    std::snprintf(g, sizeof g, "growth %g", o.mcmcGrowth);
    say(g);
  } else {
    say("strategy " + o.strategy);
  }
  if (free("sh_interval")) o.shInterval = 500;
  say("SH degree up every " + std::to_string(o.shInterval) + " steps");
  // A learned background needs photos without see-through pixels; a random one is the user's other choice.
  if (free("learn_background") && free("random_background") && !alpha) o.learnBackground = true;
  say(o.learnBackground ? "learned background" : o.randomBackground ? "random background" : "fixed background");
  return {name, "preset capture (" + why + "): " + chose + "; --preset classic for the default strategy"};
}

}  // namespace splatrel
