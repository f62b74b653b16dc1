#include "engine/train/ray_seeds.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace splatrel {

namespace {
// Where world point p lands in `cam`'s pixel coordinates (centers at +0.5) and at which depth; false behind it.
bool project(const Camera& cam, const glm::vec3& p, glm::vec2& px, float& depth) {
  const glm::vec4 c = cam.viewmat * glm::vec4(p, 1.0f);
  if (!(c.z > 1e-4f)) return false;
  px = glm::vec2(cam.fx * c.x / c.z + cam.cx, cam.fy * c.y / c.z + cam.cy);
  depth = c.z;
  return true;
}

struct DepthBand {
  float lo = 0, hi = 0;
};
// Cells of `cell` x `cell` pixels of one view; a cell is covered where a cloud point falls in it or a neighbour.
struct Coverage {
  int cell = 8, cols = 0, rows = 0;
  std::vector<uint8_t> covered;
  bool at(int x, int y) const { return covered[size_t(y / cell) * cols + x / cell] != 0; }
};
// The 5th..95th percentile depth of the cloud's points in front of `cam` and inside its image, and the cells the
// cloud covers.
bool viewDepthBand(const Camera& cam, const std::vector<glm::vec3>& pts, int cell, DepthBand& band, Coverage& cover) {
  std::vector<float> z;
  cover.cell = std::max(1, cell);
  cover.cols = (cam.width + cover.cell - 1) / cover.cell;
  cover.rows = (cam.height + cover.cell - 1) / cover.cell;
  cover.covered.assign(size_t(cover.cols) * cover.rows, 0);
  for (const auto& p : pts) {
    glm::vec2 px;
    float depth;
    if (!project(cam, p, px, depth)) continue;
    const float u = px.x, v = px.y;
    if (!(u >= 0 && v >= 0 && u < float(cam.width) && v < float(cam.height))) continue;
    z.push_back(depth);
    if (cell <= 0) continue;
    const int cx = int(u) / cover.cell, cy = int(v) / cover.cell;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if (cx + dx >= 0 && cy + dy >= 0 && cx + dx < cover.cols && cy + dy < cover.rows)
          cover.covered[size_t(cy + dy) * cover.cols + cx + dx] = 1;
  }
  if (z.size() < 16) return false;
  std::sort(z.begin(), z.end());
  band.lo = z[z.size() * 5 / 100];
  band.hi = z[std::min(z.size() - 1, z.size() * 95 / 100)];
  return band.lo > 0 && band.hi >= band.lo;
}

// Mean absolute difference of the 3x3 patches of a at (ax, ay) and b at (bx, by); -1 where one leaves its image.
float patchCost(const Image& a, int ax, int ay, const Image& b, int bx, int by) {
  if (ax < 1 || ay < 1 || ax + 1 >= a.width || ay + 1 >= a.height) return -1;
  if (bx < 1 || by < 1 || bx + 1 >= b.width || by + 1 >= b.height) return -1;
  const int ch = std::min(3, std::min(a.channels, b.channels));
  float s = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx)
      for (int c = 0; c < ch; ++c) s += std::abs(a.at(ax + dx, ay + dy, c) - b.at(bx + dx, by + dy, c));
  return s / float(9 * ch);
}

// Pixel of `cam` that world point p falls in; false behind the camera.
bool pixelOf(const Camera& cam, const glm::vec3& p, int& x, int& y) {
  glm::vec2 px;
  float depth;
  if (!project(cam, p, px, depth) || !(std::abs(px.x) < 1e6f && std::abs(px.y) < 1e6f)) return false;
  x = int(std::floor(px.x));
  y = int(std::floor(px.y));
  return true;
}
}  // namespace

RaySeeds raySeeds(const Dataset& ds, size_t count, uint32_t seed, const RaySeedOptions& o) {
  RaySeeds out;
  if (ds.points.empty() || ds.train.empty() || count == 0) return out;
  std::vector<size_t> views;
  std::vector<DepthBand> bands;
  std::vector<Coverage> covers;
  for (size_t v = 0; v < ds.train.size(); ++v) {
    DepthBand b;
    Coverage cover;
    if (ds.train[v].rgb.width > 2 && viewDepthBand(ds.train[v].camera, ds.points, o.coverCell, b, cover)) {
      views.push_back(v);
      bands.push_back(b);
      covers.push_back(std::move(cover));
    }
  }
  if (views.empty()) return out;
  // Each view's nearest other training views by camera position (ties by index).
  std::vector<std::vector<size_t>> near(views.size());
  for (size_t k = 0; k < views.size(); ++k) {
    std::vector<std::pair<float, size_t>> d;
    const glm::vec3 c = ds.train[views[k]].camera.center();
    for (size_t v = 0; v < ds.train.size(); ++v)
      if (v != views[k] && ds.train[v].rgb.width > 2) d.push_back({glm::distance(c, ds.train[v].camera.center()), v});
    std::sort(d.begin(), d.end());
    for (size_t i = 0; i < d.size() && int(i) < o.neighbours; ++i) near[k].push_back(d[i].second);
  }
  std::mt19937 rng(seed * 2246822519u + 374761393u);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const size_t start = size_t(rng() % views.size());
  const size_t draws = count * size_t(std::max(1, o.drawsPerSeed));
  std::vector<float> costs;
  for (size_t i = 0; i < draws && out.points.size() < count; ++i) {
    const size_t k = (start + i) % views.size();
    const View& view = ds.train[views[k]];
    const Image& img = view.rgb;
    const int x = std::min(img.width - 1, int(u(rng) * float(img.width)));
    const int y = std::min(img.height - 1, int(u(rng) * float(img.height)));
    const float jitter = u(rng);
    ++out.tried;
    if (o.coverCell > 0 && covers[k].at(x, y)) continue;  // the cloud has points there
    // The pixel's ray once (pointAt inverts the view matrix): the point at depth z is origin + z ray.
    const glm::vec3 origin = view.camera.pointAt(float(x) + 0.5f, float(y) + 0.5f, 0.0f);
    const glm::vec3 ray = view.camera.pointAt(float(x) + 0.5f, float(y) + 0.5f, 1.0f) - origin;
    float best = -1, bestZ = 0;
    costs.clear();
    for (int d = 0; d < o.depths; ++d) {
      const float z = bands[k].lo * std::pow(bands[k].hi / bands[k].lo, (float(d) + jitter) / float(o.depths));
      const glm::vec3 p = origin + z * ray;
      float sum = 0;
      int seen = 0;
      for (size_t n : near[k]) {
        int nx, ny;
        if (!pixelOf(ds.train[n].camera, p, nx, ny)) continue;
        const float c = patchCost(img, x, y, ds.train[n].rgb, nx, ny);
        if (c < 0) continue;
        sum += c;
        ++seen;
      }
      if (seen < 2) continue;
      const float cost = sum / float(seen);
      costs.push_back(cost);
      if (best < 0 || cost < best) {
        best = cost;
        bestZ = z;
      }
    }
    if (best < 0 || best > o.maxCost || costs.size() < 4) continue;
    std::nth_element(costs.begin(), costs.begin() + costs.size() / 2, costs.end());
    if (!(best < o.distinct * costs[costs.size() / 2])) continue;
    out.points.push_back(origin + bestZ * ray);
    glm::vec3 c(0.5f);
    for (int ch = 0; ch < std::min(3, img.channels); ++ch) c[ch] = img.at(x, y, ch);
    out.colors.push_back(c);
  }
  return out;
}

}  // namespace splatrel
