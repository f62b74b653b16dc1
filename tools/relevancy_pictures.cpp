#include "tools/relevancy_pictures.h"

#include <algorithm>
#include <map>
#include <utility>

namespace splatrel {

glm::vec3 viridis(float t) {
  t = std::clamp(t, 0.0f, 1.0f);
  const glm::vec3 c0(0.2777273272234177f, 0.005407344544966578f, 0.3340998053353061f),
      c1(0.1050930431085774f, 1.404613529898575f, 1.384590162594685f), c2(-0.3308618287255563f, 0.214847559468213f, 0.09509516302823659f),
      c3(-4.634230498983486f, -5.799100973351585f, -19.33244095627987f), c4(6.228269936347081f, 14.17993336680509f, 56.69055662738239f),
      c5(4.776384997670288f, -13.74514537774601f, -65.35303263337234f), c6(-5.435455855934631f, 4.645852612178535f, 26.3124352495832f);
  return glm::clamp(c0 + t * (c1 + t * (c2 + t * (c3 + t * (c4 + t * (c5 + t * c6))))), glm::vec3(0.0f), glm::vec3(1.0f));
}

Image heatOverlay(const FieldView& v, const std::vector<float>& rho, float threshold, int markX, int markY) {
  Image out;
  out.width = v.camera.width, out.height = v.camera.height, out.channels = 3;
  out.pixels.resize(size_t(out.width) * out.height * 3);
  for (size_t p = 0; p < rho.size(); ++p) {
    float g = 0.299f * v.rgb[p * 3] + 0.587f * v.rgb[p * 3 + 1] + 0.114f * v.rgb[p * 3 + 2];
    glm::vec3 c(0.35f * g + 0.1f);
    if (rho[p] > threshold) c = glm::mix(c, viridis((rho[p] - threshold) / (1.0f - threshold)), 0.85f);
    for (int k = 0; k < 3; ++k) out.pixels[p * 3 + k] = c[k];
  }
  for (int d = -3; d <= 3; ++d)  // the click as a red cross
    for (auto [x, y] : {std::pair{markX + d, markY}, std::pair{markX, markY + d}})
      if (x >= 0 && y >= 0 && x < out.width && y < out.height) {
        out.at(x, y, 0) = 1.0f, out.at(x, y, 1) = 0.0f, out.at(x, y, 2) = 0.0f;
      }
  return out;
}

Image tintedAnswer(const Image& render, const std::vector<float>& answer, const std::vector<float>& others) {
  Image pic = render;
  for (size_t p = 0; p < answer.size(); ++p)
    for (int k = 0; k < 3; ++k) {
      float& c = pic.pixels[p * 3 + size_t(k)];
      const float tint = answer[p] > 0.5f ? (k == 0 ? 1.0f : 0.15f) : others[p] > 0.5f ? (k == 1 ? 0.9f : 0.2f) : -1.0f;
      c = tint >= 0 ? 0.45f * c + 0.55f * tint : 0.6f * c;
    }
  return pic;
}

std::vector<RankedInstance> rankInstances(const std::vector<float>& rho, const std::vector<uint16_t>& inst) {
  std::map<int, std::pair<double, size_t>> acc;
  for (size_t p = 0; p < rho.size(); ++p)
    if (inst[p]) acc[inst[p]].first += rho[p], acc[inst[p]].second++;
  std::vector<RankedInstance> ranked;
  for (const auto& [id, s] : acc) ranked.push_back({s.first / double(s.second), id, s.second});
  std::sort(ranked.begin(), ranked.end(),
            [](const RankedInstance& a, const RankedInstance& b) { return a.mean != b.mean ? a.mean > b.mean : a.id > b.id; });
  return ranked;
}

Image answerComparison(const FieldView& fv, const Image& heat, const std::vector<uint16_t>& inst, const std::set<int>& answers,
                       int clicked) {
  const int W = fv.camera.width, H = fv.camera.height;
  Image cmp;
  cmp.width = 3 * W + 8, cmp.height = H, cmp.channels = 3;
  cmp.pixels.assign(size_t(cmp.width) * H * 3, 1.0f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const size_t p = size_t(y) * W + x;
      float g = 0.35f * (0.299f * fv.rgb[p * 3] + 0.587f * fv.rgb[p * 3 + 1] + 0.114f * fv.rgb[p * 3 + 2]) + 0.1f;
      glm::vec3 gt = answers.count(inst[p]) ? glm::vec3(0.2f, 0.9f, 0.3f) : inst[p] == clicked ? glm::vec3(0.9f, 0.2f, 0.2f) : glm::vec3(g);
      for (int c = 0; c < 3; ++c) {
        cmp.at(x, y, c) = fv.rgb[p * 3 + c];
        cmp.at(W + 4 + x, y, c) = heat.at(x, y, c);
        cmp.at(2 * W + 8 + x, y, c) = gt[c];
      }
    }
  return cmp;
}

}  // namespace splatrel
