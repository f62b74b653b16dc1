// Ray seeds (engine/train/ray_seeds.h): initial points on training rays, colored by their pixel, at the depth where
// the neighbour views agree.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>

#include "engine/train/ray_seeds.h"

using namespace splatrel;

namespace {
constexpr float kPlaneZ = 6.0f;
// A camera at `eye` looking down +z (OpenCV convention: viewmat = translation by -eye).
Camera camera(glm::vec3 eye, int w, int h) {
  Camera c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = 80.0f;
  c.cx = w / 2.0f;
  c.cy = h / 2.0f;
  c.viewmat = glm::mat4(1.0f);
  c.viewmat[3] = glm::vec4(-eye, 1.0f);
  return c;
}
glm::vec3 texture(float X, float Y) {
  return {0.5f + 0.5f * std::sin(3.0f * X) * std::cos(2.0f * Y), 0.5f + 0.5f * std::sin(5.0f * Y + 1.0f),
          0.5f + 0.5f * std::cos(4.0f * X - 2.0f * Y)};
}
// The view of a textured plane z = kPlaneZ (flat: one color everywhere).
View view(glm::vec3 eye, bool flat = false, int w = 64, int h = 48) {
  View v;
  v.camera = camera(eye, w, h);
  v.rgb.width = w;
  v.rgb.height = h;
  v.rgb.channels = 3;
  v.rgb.pixels.resize(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float t = (kPlaneZ - eye.z);
      const glm::vec3 c =
          flat ? glm::vec3(0.8f)
               : texture((x + 0.5f - v.camera.cx) / v.camera.fx * t + eye.x, (y + 0.5f - v.camera.cy) / v.camera.fy * t + eye.y);
      for (int k = 0; k < 3; ++k) v.rgb.at(x, y, k) = c[k];
    }
  return v;
}
// Four views of the plane; a point cloud on it and around it (depths 4..8), which sets the depth band.
Dataset dataset(bool flat = false) {
  Dataset ds;
  for (glm::vec3 eye : {glm::vec3(0, 0, 0), glm::vec3(0.4f, 0, 0), glm::vec3(-0.4f, 0, 0), glm::vec3(0, 0.3f, 0)})
    ds.train.push_back(view(eye, flat));
  for (int i = 0; i < 200; ++i) {
    const float t = float(i) / 199.0f;
    ds.points.push_back({std::sin(7.0f * t) * 1.5f, std::cos(5.0f * t) * 1.0f, 4.0f + 4.0f * t});
    ds.pointColors.push_back(glm::vec3(0.5f));
  }
  return ds;
}
}  // namespace

TEST_CASE("ray seeds: on a training ray through a pixel center, with its color, at the depth the neighbour views agree on", "[init]") {
  const Dataset ds = dataset();
  RaySeedOptions all;
  all.coverCell = 0;  // the cloud covers these small views: every pixel may seed
  const RaySeeds s = raySeeds(ds, 200, 3, all);
  REQUIRE(s.colors.size() == s.points.size());
  CHECK(s.points.size() >= 150);  // a textured plane: most pixels match distinctly
  for (size_t i = 0; i < s.points.size(); ++i) {
    INFO("seed " << i << " at " << s.points[i].x << ", " << s.points[i].y << ", " << s.points[i].z);
    bool found = false;
    for (size_t v = 0; v < ds.train.size() && !found; ++v) {
      const View& view = ds.train[v];
      const glm::vec4 c = view.camera.viewmat * glm::vec4(s.points[i], 1.0f);
      const float u = view.camera.fx * c.x / c.z + view.camera.cx, w = view.camera.fy * c.y / c.z + view.camera.cy;
      if (std::abs(u - std::floor(u) - 0.5f) > 1e-3f || std::abs(w - std::floor(w) - 0.5f) > 1e-3f) continue;
      const int x = int(std::floor(u)), y = int(std::floor(w));
      if (x < 0 || y < 0 || x >= view.rgb.width || y >= view.rgb.height) continue;
      found = s.colors[i] == glm::vec3(view.rgb.at(x, y, 0), view.rgb.at(x, y, 1), view.rgb.at(x, y, 2));
    }
    CHECK(found);
    // Half a pixel of disparity (the patches match at whole pixels) is about 0.6 in depth here; the band is 4..8.
    CHECK(std::abs(s.points[i].z - kPlaneZ) < 0.8f);
  }
  // Deterministic in the seed; another seed draws other pixels.
  CHECK(raySeeds(ds, 200, 3, all).points == s.points);
  CHECK(raySeeds(ds, 200, 4, all).points != s.points);
  CHECK(raySeeds(ds, 200, 3).tried > s.tried);  // the coverage rule skips pixels
}

TEST_CASE("ray seeds: no seed where the point cloud covers the pixel's cell or a neighbour cell", "[init]") {
  Dataset ds = dataset();
  // A cloud along one ray of the first view (depths 4..8): it covers that view's cells around pixel (12, 10).
  ds.points.clear();
  for (int i = 0; i < 40; ++i) ds.points.push_back(glm::vec3(-0.25f, -0.175f, 1.0f) * (4.0f + 0.1f * float(i)));
  ds.pointColors.assign(ds.points.size(), glm::vec3(0.5f));
  const RaySeeds s = raySeeds(ds, 300, 2);
  REQUIRE(s.points.size() > 50);
  size_t fromFirst = 0;
  for (size_t i = 0; i < s.points.size(); ++i) {
    const Camera& cam = ds.train[0].camera;
    const glm::vec4 c = cam.viewmat * glm::vec4(s.points[i], 1.0f);
    const float u = cam.fx * c.x / c.z + cam.cx, w = cam.fy * c.y / c.z + cam.cy;
    if (std::abs(u - std::floor(u) - 0.5f) > 1e-3f || std::abs(w - std::floor(w) - 0.5f) > 1e-3f) continue;
    const int x = int(std::floor(u)), y = int(std::floor(w));
    if (s.colors[i] != glm::vec3(ds.train[0].rgb.at(x, y, 0), ds.train[0].rgb.at(x, y, 1), ds.train[0].rgb.at(x, y, 2))) continue;
    ++fromFirst;  // a seed of the first view: outside cells 0..2 x 0..2 (pixels under 24, 24) the cloud covers there
    CHECK((x >= 24 || y >= 24));
  }
  CHECK(fromFirst > 10);
}

TEST_CASE("ray seeds: none where the views are one flat color, without a point cloud, or from a view that sees under 16 points", "[init]") {
  const RaySeeds flat = raySeeds(dataset(true), 50, 1);
  CHECK(flat.tried > 0);
  CHECK(flat.points.empty());
  Dataset ds = dataset();
  CHECK(raySeeds(ds, 0, 1).points.empty());
  Dataset bare = ds;
  bare.points.clear();
  bare.pointColors.clear();
  CHECK(raySeeds(bare, 100, 1).points.empty());
  // A fifth view behind the plane looking on (the points behind it): it gets no seeds.
  ds.train.push_back(view({0, 0, 20}));
  const RaySeeds s = raySeeds(ds, 90, 1);
  CHECK(s.points.size() >= 60);
  for (const auto& p : s.points) CHECK(p.z < 20.0f);
}
