#include "fields/supervision/mark_labels.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <stdexcept>

#include "fields/supervision/set_of_mark.h"

namespace splatrel {

namespace {
struct Extent {
  int w = 0, h = 0;
};

// The drawn size of a number at a font height (cached: every view asks for the same few).
Extent textExtent(const std::string& text, int px) {
  static std::mutex mu;
  static std::map<std::pair<std::string, int>, Extent> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache.find({text, px});
  if (it != cache.end()) return it->second;
  const OIIO::ROI r = OIIO::ImageBufAlgo::text_size(text, px, markFontPath());
  if (!r.defined()) throw std::runtime_error(markFontPath() + ": cannot measure text with this font (" + OIIO::geterror() + ")");
  const Extent e{r.xend - r.xbegin, r.yend - r.ybegin};
  cache[{text, px}] = e;
  return e;
}

int padOf(int px) { return std::max(2, px / 6); }

MarkLabel boxAt(int mark, int cx, int cy, int px, int W, int H) {
  const Extent e = textExtent(std::to_string(mark), px);
  const int pad = padOf(px), bw = std::min(W, e.w + 2 * pad), bh = std::min(H, e.h + 2 * pad);
  MarkLabel l;
  l.mark = mark;
  l.fontPixels = px;
  l.x0 = std::clamp(cx - bw / 2, 0, W - bw), l.y0 = std::clamp(cy - bh / 2, 0, H - bh);
  l.x1 = l.x0 + bw, l.y1 = l.y0 + bh;
  return l;
}

bool overlaps(const MarkLabel& a, const MarkLabel& b) { return a.x0 < b.x1 && b.x0 < a.x1 && a.y0 < b.y1 && b.y0 < a.y1; }
}  // namespace

const std::string& markFontPath() {
  static const std::string path = "/usr/share/fonts/truetype/dejavu/DejaVuSans-Bold.ttf";
  if (!std::filesystem::is_regular_file(path))
    throw std::runtime_error(path +
                             ": the Set-of-Mark font is missing (Debian package fonts-dejavu-core; tools/install_deps.sh installs it)");
  return path;
}

int markFontPixels(int width, int height) { return std::max(11, int(std::lround(std::min(width, height) / 16.0))); }

std::vector<MarkLabel> placeMarkLabels(const std::vector<uint16_t>& map, int W, int H) {
  const std::vector<int> dist = markInteriorDistance(map, W, H);
  std::map<int, std::vector<std::pair<int, uint32_t>>> cand;  // mark -> (distance, pixel), most interior first
  for (size_t p = 0; p < map.size(); ++p)
    if (map[p]) cand[map[p]].push_back({dist[p], uint32_t(p)});
  std::vector<int> order;
  for (auto& [m, c] : cand) {
    std::stable_sort(c.begin(), c.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    order.push_back(m);
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return cand[a].size() < cand[b].size(); });
  const int base = markFontPixels(W, H);
  std::vector<int> sizes{base};
  for (int px : {int(std::lround(base * 0.75)), 9})
    if (px >= 9 && px < sizes.back()) sizes.push_back(px);
  std::vector<MarkLabel> placed;
  auto isFree = [&](const MarkLabel& b) {
    for (const MarkLabel& o : placed)
      if (overlaps(b, o)) return false;
    return true;
  };
  std::vector<int> integral(size_t(W + 1) * size_t(H + 1));
  for (int m : order) {
    // Pixels of this mark, summed: a box lies inside the mask when it holds as many as its area.
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        integral[size_t(y + 1) * (W + 1) + x + 1] = (map[size_t(y) * W + x] == m) + integral[size_t(y) * (W + 1) + x + 1] +
                                                    integral[size_t(y + 1) * (W + 1) + x] - integral[size_t(y) * (W + 1) + x];
    auto inside = [&](const MarkLabel& b) {
      const int s = integral[size_t(b.y1) * (W + 1) + b.x1] - integral[size_t(b.y0) * (W + 1) + b.x1] -
                    integral[size_t(b.y1) * (W + 1) + b.x0] + integral[size_t(b.y0) * (W + 1) + b.x0];
      return s == (b.x1 - b.x0) * (b.y1 - b.y0);
    };
    const auto& c = cand[m];
    const size_t tries = std::min<size_t>(c.size(), 6000);
    bool done = false;
    for (int px : sizes) {
      for (size_t k = 0; k < tries && !done; ++k) {
        const MarkLabel b = boxAt(m, int(c[k].second % uint32_t(W)), int(c[k].second / uint32_t(W)), px, W, H);
        if (inside(b) && isFree(b)) placed.push_back(b), placed.back().insideMask = true, done = true;
      }
      if (done) break;
    }
    // Too small or too crowded for a box inside: the smallest size on the mask's most interior free pixel, else the
    // free position nearest its most interior pixel.
    for (size_t k = 0; k < tries && !done; ++k) {
      const MarkLabel b = boxAt(m, int(c[k].second % uint32_t(W)), int(c[k].second / uint32_t(W)), sizes.back(), W, H);
      if (isFree(b)) placed.push_back(b), done = true;
    }
    if (!done) {
      const int ax = int(c[0].second % uint32_t(W)), ay = int(c[0].second / uint32_t(W));
      MarkLabel best = boxAt(m, ax, ay, sizes.back(), W, H);
      long bestD = -1;
      for (int y = 0; y < H; y += 2)
        for (int x = 0; x < W; x += 2) {
          const MarkLabel b = boxAt(m, x, y, sizes.back(), W, H);
          const long d = long(x - ax) * (x - ax) + long(y - ay) * (y - ay);
          if ((bestD < 0 || d < bestD) && isFree(b)) best = b, bestD = d;
        }
      placed.push_back(best);  // a full image (no free place at all) is the only way two boxes can meet
    }
  }
  std::sort(placed.begin(), placed.end(), [](const MarkLabel& a, const MarkLabel& b) { return a.mark < b.mark; });
  return placed;
}

void drawMarkLabels(Image& img, const std::vector<MarkLabel>& labels) {
  if (img.channels != 3) throw std::runtime_error("drawMarkLabels: the image must have 3 channels");
  for (const MarkLabel& l : labels)
    for (int y = l.y0; y < l.y1; ++y)
      for (int x = l.x0; x < l.x1; ++x)
        for (int k = 0; k < 3; ++k) img.at(x, y, k) = 0.08f;
  OIIO::ImageBuf buf(OIIO::ImageSpec(img.width, img.height, 3, OIIO::TypeDesc::FLOAT), img.pixels.data());
  const float white[3] = {1.0f, 1.0f, 1.0f};
  for (const MarkLabel& l : labels) {
    const OIIO::ROI box(l.x0, l.x1, l.y0, l.y1, 0, 1, 0, 3);
    if (!OIIO::ImageBufAlgo::render_text(buf, (l.x0 + l.x1) / 2, (l.y0 + l.y1) / 2, std::to_string(l.mark), l.fontPixels, markFontPath(),
                                         white, OIIO::ImageBufAlgo::TextAlignX::Center, OIIO::ImageBufAlgo::TextAlignY::Center, 0, box))
      throw std::runtime_error(markFontPath() + ": cannot draw mark " + std::to_string(l.mark) + " (" + buf.geterror() + ")");
  }
}

}  // namespace splatrel
