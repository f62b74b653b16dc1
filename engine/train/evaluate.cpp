#include "engine/train/evaluate.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <stdexcept>

#include "engine/io/image_io.h"
#include "engine/optim/image_loss.h"
#include "engine/train/trainer.h"

namespace splatrel {

EvalResult evaluateViews(VulkanContext& ctx, const GaussianModel& m, int shDegree, const std::vector<View>& views, const glm::vec3& bg,
                         const std::string& pngDir) {
  auto t0 = std::chrono::steady_clock::now();
  SplatRasterizer r(ctx, m.featureChannels);
  GaussianDeviceArrays dev(ctx, "eval.");
  EvalResult out;
  if (!pngDir.empty()) std::filesystem::create_directories(pngDir);
  for (size_t i = 0; i < views.size(); ++i) {
    const View& v = views[i];
    std::vector<float> rgb = renderRgb(r, dev, m, v.camera, shDegree, bg);
    std::string name = std::filesystem::path(v.imagePath).stem().string();
    if (!pngDir.empty()) {
      Image img{v.camera.width, v.camera.height, 3, rgb};
      savePng((std::filesystem::path(pngDir) / (name + ".png")).string(), img);
    }
    if (v.rgb.pixels.empty()) continue;
    if (v.rgb.width != v.camera.width || v.rgb.height != v.camera.height)
      throw std::runtime_error(v.imagePath + ": image size differs from its camera");
    for (auto& x : rgb) x = std::clamp(x, 0.0f, 1.0f);
    out.names.push_back(name);
    out.psnr.push_back(psnr(rgb, v.rgb.pixels));
    out.ssim.push_back(ssim(rgb, v.rgb.pixels, v.camera.width, v.camera.height));
  }
  for (size_t i = 0; i < out.psnr.size(); ++i) {
    out.meanPsnr += out.psnr[i] / double(out.psnr.size());
    out.meanSsim += out.ssim[i] / double(out.ssim.size());
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace splatrel
