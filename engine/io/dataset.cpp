// loadDataset: which reader a folder takes (one file per format: dataset_blender.cpp, dataset_nerfstudio.cpp,
// dataset_colmap.cpp; OpenSplat's input_data dispatch), and what they share: errors, a view's image, the held-out
// split, undistortion, the cameras' extent.
#include "engine/io/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "engine/io/dataset_readers.h"

namespace splatrel {

namespace fs = std::filesystem;

namespace datasets {

namespace {

// The alpha of an image with one (RGBA, gray + alpha) as bytes, resampled like its color; empty without one.
std::vector<uint8_t> alphaBytes(const Image& img, const Camera& cam, const Distortion& d) {
  if (img.channels != 4 && img.channels != 2) return {};
  Image a{img.width, img.height, 1, std::vector<float>(size_t(img.width) * img.height)};
  for (size_t p = 0; p < a.pixels.size(); ++p) a.pixels[p] = img.pixels[p * size_t(img.channels) + size_t(img.channels) - 1];
  if (d.any()) a = undistort(a, cam, d);
  std::vector<uint8_t> out(a.pixels.size());
  for (size_t p = 0; p < out.size(); ++p) out[p] = uint8_t(std::lround(std::clamp(a.pixels[p], 0.0f, 1.0f) * 255.0f));
  return out;
}

}  // namespace

void fail(const std::string& file, const std::string& msg) { throw std::runtime_error(file + ": " + msg); }

void setViewImage(View& v, const Image& full, const Camera& cam, const Distortion& d, const DatasetOptions& opt) {
  Image img = downscale(full, opt.downscale);
  const float bg[3] = {opt.background.x, opt.background.y, opt.background.z};
  v.alphaChannel = img.channels == 4 || img.channels == 2;
  v.rgb = compositeRgb(img, bg);
  if (d.any()) v.rgb = undistort(v.rgb, cam, d);
  if (opt.keepAlpha) v.alpha = alphaBytes(img, cam, d);
}

bool heldOut(size_t i, const DatasetOptions& opt) { return opt.testEvery > 0 && i % size_t(opt.testEvery) == 0; }

}  // namespace datasets

namespace {

void computeExtent(Dataset& ds) {
  glm::dvec3 c(0.0);
  for (const View& v : ds.train) c += glm::dvec3(v.camera.center());
  c /= double(std::max<size_t>(1, ds.train.size()));
  double r = 0;
  for (const View& v : ds.train) r = std::max(r, glm::length(glm::dvec3(v.camera.center()) - c));
  ds.center = glm::vec3(c);
  ds.extent = float(std::max(1e-3, r * 1.1));
  // The point nearest to every optical axis (least squares): where the cameras look.
  glm::dmat3 A(0.0);
  glm::dvec3 b(0.0), meanDir(0.0);
  for (const View& v : ds.train) {
    glm::dmat3 R(glm::dmat4(v.camera.viewmat));
    glm::dvec3 d = glm::normalize(glm::transpose(R) * glm::dvec3(0, 0, 1));
    glm::dmat3 P = glm::dmat3(1.0) - glm::outerProduct(d, d);
    A += P;
    b += P * glm::dvec3(v.camera.center());
    meanDir += d;
  }
  // Axes that (nearly) meet: their meeting point. One camera or parallel axes: the point of the mean axis nearest
  // to the world origin when it lies in front of the cameras (synthetic scenes sit there), else one unit ahead.
  glm::dvec3 look;
  if (ds.train.size() >= 2 && std::abs(glm::determinant(A)) > 1e-6 * std::pow(double(ds.train.size()), 3)) {
    look = glm::inverse(A) * b;
  } else {
    glm::dvec3 d = glm::length(meanDir) > 0 ? glm::normalize(meanDir) : glm::dvec3(0, 0, 1);
    double t = glm::dot(-c, d);
    look = c + d * (t > 1e-3 ? t : 1.0);
  }
  ds.lookAt = glm::vec3(look);
  // Cameras all in one place (a single view): the scene scale is the distance to what they look at.
  if (r < 1e-6) ds.extent = float(std::max(1e-3, 1.1 * glm::length(look - c)));
}

}  // namespace

Image undistort(const Image& img, const Camera& cam, const Distortion& d) {
  if (!d.any()) return img;
  Image out = img;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      double u = (x + 0.5 - cam.cx) / cam.fx, v = (y + 0.5 - cam.cy) / cam.fy;
      double r2 = u * u + v * v, radial = 1 + d.k1 * r2 + d.k2 * r2 * r2;
      double ud = u * radial + 2 * d.p1 * u * v + d.p2 * (r2 + 2 * u * u);
      double vd = v * radial + d.p1 * (r2 + 2 * v * v) + 2 * d.p2 * u * v;
      double sx = ud * cam.fx + cam.cx - 0.5, sy = vd * cam.fy + cam.cy - 0.5;
      // Far outside the image (strong distortion at the corners, or garbage): clamp before the conversion to int.
      sx = std::isfinite(sx) ? std::clamp(sx, -2.0, double(img.width) + 1) : -2.0;
      sy = std::isfinite(sy) ? std::clamp(sy, -2.0, double(img.height) + 1) : -2.0;
      int x0 = int(std::floor(sx)), y0 = int(std::floor(sy));
      double fx = sx - x0, fy = sy - y0;
      for (int c = 0; c < img.channels; ++c) {
        auto at = [&](int xx, int yy) {
          xx = std::clamp(xx, 0, img.width - 1);
          yy = std::clamp(yy, 0, img.height - 1);
          return double(img.at(xx, yy, c));
        };
        double val = (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) + fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
        out.at(x, y, c) = float(val);
      }
    }
  return out;
}

Dataset loadDataset(const std::string& path, const DatasetOptions& opt) {
  if (opt.downscale < 1) throw std::runtime_error("--downscale must be at least 1");
  Dataset ds;
  fs::path p(path);
  if (!fs::exists(p)) throw std::runtime_error(path + ": dataset not found");
  ds.root = fs::is_directory(p) ? p.string() : p.parent_path().string();
  if (fs::is_regular_file(p)) {
    ds.format = "nerfstudio";
    datasets::loadNerfstudioFile(p.string(), opt, ds);
  } else if (fs::exists(p / "transforms_train.json")) {
    ds.format = "blender";
    datasets::loadBlender(p, opt, ds);
  } else if (fs::exists(p / "transforms.json")) {
    ds.format = "nerfstudio";
    datasets::loadNerfstudio(p, opt, ds);
  } else if (fs::exists(p / "sparse")) {
    ds.format = "colmap";
    datasets::loadColmap(p, opt, ds);
  } else {
    throw std::runtime_error(path + ": not a dataset (expected transforms_train.json, transforms.json or sparse/0)");
  }
  computeExtent(ds);
  return ds;
}

}  // namespace splatrel
