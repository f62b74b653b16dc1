#pragma once
// Defaults by data (--preset): capture for photos, classic for images with alpha, filled in where no flag was given.
#include <set>
#include <string>

#include "engine/io/dataset.h"
#include "engine/train/fit_options.h"

namespace splatrel {

// What a fit uses where no flag says otherwise, by the kind of images (measured in docs/perf.md, "Defaults"):
//  - capture: images without an alpha channel (photos: COLMAP, nerfstudio captures). MCMC densification with
//    growth 0.2 per refinement, the SH degree raised every 500 steps, a learned background, and a Gaussian budget of
//    one per 36 training pixels (rounded up to 10,000, at most the table's --max-gaussians). With --init-ply or
//    --absgrad the strategy and the cap stay the default's.
//  - classic: images with an alpha channel (synthetic renders: Blender, the project's scenes): FitOptions' own
//    initializers, the default strategy.
// FitOptions{} is the classic set; the preset is applied on top of it by applyPreset, which fit calls after loading
// the data and before the Trainer.
struct ResolvedPreset {
  std::string name;     // "capture" or "classic"
  std::string summary;  // one line for fit's first lines: what was chosen and why
};

// Resolves o.preset ("auto", "capture", "classic") against the data and sets the preset's values on every option
// whose config key is not in `given` (the flags the user gave). o.preset becomes the resolved name.
ResolvedPreset applyPreset(FitOptions& o, const Dataset& ds, const std::set<std::string>& given);

// The capture preset's Gaussian budget for these training views.
size_t captureBudget(const Dataset& ds);

}  // namespace splatrel
