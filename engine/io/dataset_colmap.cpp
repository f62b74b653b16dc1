// COLMAP models (sparse/0 or sparse: cameras, images and points3D, text or binary), the images beside them in
// images/; every testEvery-th image (by name) held out.
#include <glm/gtc/quaternion.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "engine/io/byte_io.h"
#include "engine/io/dataset.h"
#include "engine/io/dataset_readers.h"
#include "engine/io/image_io.h"

namespace splatrel::datasets {

namespace fs = std::filesystem;

namespace {

struct ColmapCamera {
  std::string model;
  int width = 0, height = 0;
  std::vector<double> params;
};
struct ColmapImage {
  glm::dquat q;
  glm::dvec3 t;
  int camera = 0;
  std::string name;
};

const char* kModelNames[] = {
    "SIMPLE_PINHOLE",        "PINHOLE",        "SIMPLE_RADIAL",     "RADIAL", "OPENCV", "OPENCV_FISHEYE", "FULL_OPENCV", "FOV",
    "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "THIN_PRISM_FISHEYE"};
const int kModelParams[] = {3, 4, 4, 5, 8, 8, 12, 5, 4, 5, 12};

std::map<int, ColmapCamera> readCamerasBin(const std::string& file) {
  const std::string bytes = readFileBytes(file);
  ByteReader r(bytes, file);
  std::map<int, ColmapCamera> out;
  const uint64_t n = r.scalar<uint64_t>("camera count");
  if (n > 1000000) fail(file, "implausible camera count");
  for (uint64_t i = 0; i < n; ++i) {
    const std::string at = "camera " + std::to_string(i);
    const int id = r.scalar<int32_t>(at + " id");
    const int model = r.scalar<int32_t>(at + " model");
    if (model < 0 || model > 10) fail(file, "camera " + std::to_string(id) + ": unknown model id " + std::to_string(model));
    ColmapCamera c;
    c.model = kModelNames[model];
    const uint64_t w = r.scalar<uint64_t>(at + " width"), h = r.scalar<uint64_t>(at + " height");
    if (w < 1 || h < 1 || w > 32768 || h > 32768)
      fail(file, "camera " + std::to_string(id) + ": size " + std::to_string(w) + "x" + std::to_string(h) + " (1 to 32768 a side)");
    c.width = int(w);
    c.height = int(h);
    c.params = r.array<double>(uint64_t(kModelParams[model]), at + " parameters");
    out[id] = c;
  }
  return out;
}

std::map<int, ColmapCamera> readCamerasTxt(const std::string& file) {
  std::ifstream f(file);
  if (!f) fail(file, "cannot open");
  std::map<int, ColmapCamera> out;
  std::string line;
  int lineNo = 0;
  while (std::getline(f, line)) {
    ++lineNo;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    int id;
    ColmapCamera c;
    if (!(s >> id >> c.model >> c.width >> c.height))
      fail(file, "line " + std::to_string(lineNo) + ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS");
    double p;
    while (s >> p) c.params.push_back(p);
    out[id] = c;
  }
  return out;
}

std::vector<ColmapImage> readImagesBin(const std::string& file) {
  const std::string bytes = readFileBytes(file);
  ByteReader r(bytes, file);
  std::vector<ColmapImage> out;
  const uint64_t n = r.scalar<uint64_t>("image count");
  if (n > 10000000) fail(file, "implausible image count");
  for (uint64_t i = 0; i < n; ++i) {
    const std::string at = "image " + std::to_string(i);
    ColmapImage im;
    r.scalar<int32_t>(at + " id");
    double q[4], t[3];
    r.into(q, 4, at + " rotation");
    r.into(t, 3, at + " translation");
    im.q = glm::dquat(q[0], q[1], q[2], q[3]);
    im.t = glm::dvec3(t[0], t[1], t[2]);
    im.camera = r.scalar<int32_t>(at + " camera id");
    char ch;
    while ((ch = r.scalar<char>(at + " name")) != 0) im.name += ch;
    const uint64_t np = r.scalar<uint64_t>(at + " 2D point count");
    if (np > r.remaining() / 24) fail(file, "image " + im.name + ": " + std::to_string(np) + " 2D points, more than the file holds");
    r.skip(np * 24, at + " 2D points");
    out.push_back(im);
  }
  return out;
}

std::vector<ColmapImage> readImagesTxt(const std::string& file) {
  std::ifstream f(file);
  if (!f) fail(file, "cannot open");
  std::vector<ColmapImage> out;
  std::string line;
  int lineNo = 0;
  bool expectPoints = false;
  while (std::getline(f, line)) {
    ++lineNo;
    if (!line.empty() && line[0] == '#') continue;
    if (expectPoints) {
      expectPoints = false;
      continue;
    }
    if (line.empty()) continue;
    std::istringstream s(line);
    int id;
    double q[4], t[3];
    ColmapImage im;
    if (!(s >> id >> q[0] >> q[1] >> q[2] >> q[3] >> t[0] >> t[1] >> t[2] >> im.camera >> im.name))
      fail(file, "line " + std::to_string(lineNo) + ": expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    im.q = glm::dquat(q[0], q[1], q[2], q[3]);
    im.t = glm::dvec3(t[0], t[1], t[2]);
    out.push_back(im);
    expectPoints = true;
  }
  return out;
}

void readPointsBin(const std::string& file, Dataset& ds) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return;  // the points are optional
  const std::string bytes = readFileBytes(file);
  ByteReader r(bytes, file);
  const uint64_t n = r.scalar<uint64_t>("point count");
  if (n > r.remaining() / 43)
    fail(file, "claims " + std::to_string(n) + " points, more than its " + std::to_string(bytes.size()) + " bytes hold");
  for (uint64_t i = 0; i < n; ++i) {
    const std::string at = "point " + std::to_string(i);
    const uint64_t id = r.scalar<uint64_t>(at + " id");
    double xyz[3];
    r.into(xyz, 3, at + " position");
    uint8_t rgb[3];
    r.into(rgb, 3, at + " color");
    r.scalar<double>(at + " error");
    const uint64_t track = r.scalar<uint64_t>(at + " track length");
    if (track > r.remaining() / 8)
      fail(file, "point " + std::to_string(id) + ": a track of " + std::to_string(track) + " entries, longer than the file");
    r.skip(track * 8, at + " track");
    if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2]))
      fail(file, "point " + std::to_string(id) + " has a non-finite coordinate");
    ds.points.push_back(glm::vec3(xyz[0], xyz[1], xyz[2]));
    ds.pointColors.push_back(glm::vec3(rgb[0], rgb[1], rgb[2]) / 255.0f);
  }
}

void readPointsTxt(const std::string& file, Dataset& ds) {
  std::ifstream f(file);
  if (!f) return;  // the points are optional (random initialization without them)
  std::string line;
  size_t lineNo = 0;
  while (std::getline(f, line)) {
    ++lineNo;
    if (line.empty() || line[0] == '#' || line.find_first_not_of(" \t\r") == std::string::npos) continue;
    std::istringstream s(line);
    long id;
    double x, y, z;
    int r, g, b;
    if (!(s >> id >> x >> y >> z >> r >> g >> b))
      fail(file, "line " + std::to_string(lineNo) + ": expected POINT3D_ID X Y Z R G B ERROR TRACK[]");
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      fail(file, "line " + std::to_string(lineNo) + ": point " + std::to_string(id) + " has a non-finite coordinate");
    if (r < 0 || g < 0 || b < 0 || r > 255 || g > 255 || b > 255)
      fail(file, "line " + std::to_string(lineNo) + ": point " + std::to_string(id) + " has a color outside 0..255");
    ds.points.push_back(glm::vec3(x, y, z));
    ds.pointColors.push_back(glm::vec3(r, g, b) / 255.0f);
  }
}

}  // namespace

void loadColmap(const fs::path& root, const DatasetOptions& opt, Dataset& ds) {
  fs::path sparse = root / "sparse" / "0";
  if (!fs::exists(sparse)) sparse = root / "sparse";
  bool bin = fs::exists(sparse / "cameras.bin");
  std::string camFile = (sparse / (bin ? "cameras.bin" : "cameras.txt")).string();
  std::string imgFile = (sparse / (bin ? "images.bin" : "images.txt")).string();
  auto cams = bin ? readCamerasBin(camFile) : readCamerasTxt(camFile);
  auto imgs = bin ? readImagesBin(imgFile) : readImagesTxt(imgFile);
  if (bin) readPointsBin((sparse / "points3D.bin").string(), ds);
  else readPointsTxt((sparse / "points3D.txt").string(), ds);
  std::sort(imgs.begin(), imgs.end(), [](const ColmapImage& a, const ColmapImage& b) { return a.name < b.name; });
  fs::path imageDir = root / "images";
  for (size_t i = 0; i < imgs.size(); ++i) {
    const ColmapImage& im = imgs[i];
    auto it = cams.find(im.camera);
    if (it == cams.end()) fail(imgFile, "image " + im.name + " names camera " + std::to_string(im.camera) + ", absent from " + camFile);
    const ColmapCamera& c = it->second;
    const auto& p = c.params;
    Camera cam;
    cam.width = c.width;
    cam.height = c.height;
    Distortion d;
    auto need = [&](size_t k) {
      if (p.size() < k) fail(camFile, "camera " + std::to_string(im.camera) + " (" + c.model + ") has too few parameters");
    };
    if (c.model == "SIMPLE_PINHOLE") {
      need(3);
      cam.fx = cam.fy = float(p[0]);
      cam.cx = float(p[1]);
      cam.cy = float(p[2]);
    } else if (c.model == "PINHOLE") {
      need(4);
      cam.fx = float(p[0]);
      cam.fy = float(p[1]);
      cam.cx = float(p[2]);
      cam.cy = float(p[3]);
    } else if (c.model == "SIMPLE_RADIAL") {
      need(4);
      cam.fx = cam.fy = float(p[0]);
      cam.cx = float(p[1]);
      cam.cy = float(p[2]);
      d.k1 = p[3];
    } else if (c.model == "RADIAL") {
      need(5);
      cam.fx = cam.fy = float(p[0]);
      cam.cx = float(p[1]);
      cam.cy = float(p[2]);
      d.k1 = p[3];
      d.k2 = p[4];
    } else if (c.model == "OPENCV") {
      need(8);
      cam.fx = float(p[0]);
      cam.fy = float(p[1]);
      cam.cx = float(p[2]);
      cam.cy = float(p[3]);
      d.k1 = p[4];
      d.k2 = p[5];
      d.p1 = p[6];
      d.p2 = p[7];
    } else {
      fail(camFile,
           "camera model " + c.model +
               " is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV); undistort with colmap image_undistorter");
    }
    if (!(cam.fx > 0 && cam.fy > 0 && std::isfinite(cam.fx) && std::isfinite(cam.fy) && std::isfinite(cam.cx) && std::isfinite(cam.cy) &&
          std::isfinite(d.k1) && std::isfinite(d.k2) && std::isfinite(d.p1) && std::isfinite(d.p2)))
      fail(camFile, "camera " + std::to_string(im.camera) + " (" + c.model + ") has a non-finite or non-positive parameter");
    const double qn = im.q.w * im.q.w + im.q.x * im.q.x + im.q.y * im.q.y + im.q.z * im.q.z;
    if (!(qn > 1e-24 && std::isfinite(qn) && std::isfinite(im.t.x) && std::isfinite(im.t.y) && std::isfinite(im.t.z)))
      fail(imgFile, "image " + im.name + " has a non-finite pose or a zero quaternion");
    if (im.name.empty() || fs::path(im.name).is_absolute())
      fail(imgFile, "image name '" + im.name + "' must be a path relative to " + imageDir.string());
    glm::dmat3 R = glm::mat3_cast(glm::normalize(im.q));
    glm::dmat4 V(R);
    V[3] = glm::dvec4(im.t, 1.0);
    cam.viewmat = glm::mat4(V);
    View v;
    v.imagePath = (imageDir / im.name).string();
    cam.name = v.imagePath;
    Image full;
    try {
      full = loadImage(v.imagePath);
    } catch (const std::runtime_error& e) {
      fail(imgFile, "image " + im.name + ": " + e.what());
    }
    if (full.width != c.width || full.height != c.height)
      fail(v.imagePath, "image is " + std::to_string(full.width) + "x" + std::to_string(full.height) + " but " + camFile + " says " +
                            std::to_string(c.width) + "x" + std::to_string(c.height));
    if (opt.downscale > 1) cam = cam.downscaled(opt.downscale);
    setViewImage(v, full, cam, d, opt);
    v.camera = cam;
    (heldOut(i, opt) ? ds.test : ds.train).push_back(std::move(v));
  }
  if (ds.train.empty()) fail(imgFile, "no registered images");
}

}  // namespace splatrel::datasets
