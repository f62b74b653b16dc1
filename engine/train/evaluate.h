#pragma once
// PSNR / SSIM of a model on held-out views, optionally writing the renders.
#include <string>
#include <vector>

#include "engine/io/dataset.h"
#include "engine/raster/gaussian_model.h"
#include "engine/vulkan/vulkan_context.h"

namespace splatrel {

// Quality of a model on held-out views.
struct EvalResult {
  std::vector<std::string> names;
  std::vector<double> psnr, ssim;
  double meanPsnr = 0, meanSsim = 0;
  double seconds = 0;
};

// Renders every view (PNG into pngDir when it is not empty) and scores it against its image.
EvalResult evaluateViews(VulkanContext& ctx, const GaussianModel& m, int shDegree, const std::vector<View>& views,
                         const glm::vec3& background, const std::string& pngDir = "");

}  // namespace splatrel
