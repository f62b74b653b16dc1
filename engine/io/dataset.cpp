#include "engine/io/dataset.h"

#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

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

[[noreturn]] void fail(const std::string& file, const std::string& msg) { throw std::runtime_error(file + ": " + msg); }

json readJson(const std::string& path) {
  std::ifstream f(path);
  if (!f) fail(path, "cannot open");
  try {
    return json::parse(f);
  } catch (const json::exception& e) {  // parse errors, and numbers out of range ("1e400")
    fail(path, std::string("malformed JSON: ") + e.what());
  }
}

double number(const json& j, const std::string& key, const std::string& file, const std::string& where) {
  auto it = j.find(key);
  if (it == j.end()) fail(file, where + "missing field '" + key + "'");
  if (!it->is_number()) fail(file, where + "field '" + key + "' is not a number");
  double v = it->get<double>();
  if (!std::isfinite(v)) fail(file, where + "field '" + key + "' is not finite");
  return v;
}

glm::mat4 matrix4(const json& j, const std::string& file, const std::string& where) {
  if (!j.is_array() || j.size() < 3) fail(file, where + "'transform_matrix' must be a 4x4 (or 3x4) array");
  glm::mat4 m(1.0f);
  for (int r = 0; r < int(j.size()) && r < 4; ++r) {
    if (!j[r].is_array() || j[r].size() != 4) fail(file, where + "'transform_matrix' row " + std::to_string(r) + " must have 4 numbers");
    for (int c = 0; c < 4; ++c) {
      if (!j[r][c].is_number()) fail(file, where + "'transform_matrix' has a non-number");
      float v = j[r][c].get<float>();
      if (!std::isfinite(v)) fail(file, where + "'transform_matrix' has a non-finite value");
      m[c][r] = v;
    }
  }
  return m;
}

std::string resolveImage(const fs::path& base, const std::string& filePath) {
  fs::path p = base / filePath;
  if (fs::exists(p)) return p.string();
  for (const char* ext : {".png", ".jpg", ".jpeg", ".PNG", ".JPG"}) {
    fs::path q = p;
    q += ext;
    if (fs::exists(q)) return q.string();
  }
  return p.string();  // loadImage reports it missing
}

// The pinhole intrinsics of a frame (keys of the frame, else of the file's top level `j`), its size W x H.
Camera frameIntrinsics(const json& fr, const json& j, int W, int H, const std::string& file, const std::string& where, Distortion& d) {
  auto get = [&](const char* key) -> const json* {
    if (fr.contains(key)) return &fr[key];
    if (j.contains(key)) return &j[key];
    return nullptr;
  };
  auto num = [&](const char* key) { return number(fr.contains(key) ? fr : j, key, file, where); };
  Camera cam;
  cam.width = W;
  cam.height = H;
  if (get("fl_x")) {
    cam.fx = float(num("fl_x"));
    cam.fy = get("fl_y") ? float(num("fl_y")) : cam.fx;
    cam.cx = get("cx") ? float(num("cx")) : 0.5f * W;
    cam.cy = get("cy") ? float(num("cy")) : 0.5f * H;
  } else if (get("camera_angle_x")) {
    double ax = num("camera_angle_x");
    if (!(ax > 0 && ax < M_PI)) fail(file, where + "'camera_angle_x' must be in (0, pi)");
    cam.fx = float(0.5 * W / std::tan(0.5 * ax));
    cam.fy = get("camera_angle_y") ? float(0.5 * H / std::tan(0.5 * get("camera_angle_y")->get<double>())) : cam.fx;
    cam.cx = 0.5f * W;
    cam.cy = 0.5f * H;
  } else {
    fail(file, where + "no intrinsics: expected 'camera_angle_x' or 'fl_x'");
  }
  if (!(cam.fx > 0 && cam.fy > 0)) fail(file, where + "focal length must be positive");
  d = Distortion{};
  for (auto [key, dst] : {std::pair{"k1", &d.k1}, {"k2", &d.k2}, {"p1", &d.p1}, {"p2", &d.p2}})
    if (get(key)) *dst = num(key);
  if (get("k3") && get("k3")->get<double>() != 0) fail(file, where + "'k3' distortion is not supported; undistort the images first");
  if (get("camera_model") && get("camera_model")->is_string()) {
    std::string model = get("camera_model")->get<std::string>();
    if (model != "OPENCV" && model != "PINHOLE" && model != "SIMPLE_PINHOLE")
      fail(file, where + "camera_model '" + model + "' is not supported (PINHOLE or OPENCV)");
  }
  return cam;
}

Camera frameCamera(const json& fr, const json& j, int W, int H, const std::string& file, const std::string& where, Distortion& d) {
  Camera cam = frameIntrinsics(fr, j, W, H, file, where, d);
  cam.viewmat = viewFromOpenGLCameraToWorld(matrix4(fr["transform_matrix"], file, where));
  return cam;
}

// Blender (camera_angle_x) and nerfstudio (fl_x, ...) frames of one transforms file.
std::vector<View> loadTransforms(const std::string& file, const DatasetOptions& opt, bool loadImages, bool* distorted) {
  json j = readJson(file);
  if (!j.is_object()) fail(file, "top level must be an object");
  if (!j.contains("frames") || !j["frames"].is_array()) fail(file, "missing array 'frames'");
  fs::path base = fs::path(file).parent_path();
  std::vector<View> views;
  int idx = 0;
  for (const json& fr : j["frames"]) {
    std::string where = "frames[" + std::to_string(idx++) + "]: ";
    if (!fr.is_object()) fail(file, where + "must be an object");
    if (!fr.contains("file_path") || !fr["file_path"].is_string()) fail(file, where + "missing string 'file_path'");
    if (!fr.contains("transform_matrix")) fail(file, where + "missing 'transform_matrix'");
    View v;
    v.imagePath = resolveImage(base, fr["file_path"].get<std::string>());
    Image full;
    int W = 0, H = 0;
    auto get = [&](const char* key) -> const json* {
      if (fr.contains(key)) return &fr[key];
      if (j.contains(key)) return &j[key];
      return nullptr;
    };
    if (get("w") && get("h")) {
      const json* wj = get("w");
      const json* hj = get("h");
      if (!wj->is_number() || !hj->is_number()) fail(file, where + "'w' and 'h' must be numbers");
      const double w = wj->get<double>(), h = hj->get<double>();
      if (!(w >= 1 && w <= 32768 && h >= 1 && h <= 32768))
        fail(file, where + "image size 'w' x 'h' = " + std::to_string(w) + " x " + std::to_string(h) + " (1 to 32768 a side)");
      W = int(w);
      H = int(h);
    }
    if (loadImages || W == 0) {
      full = loadImage(v.imagePath);
      if (W && (full.width != W || full.height != H))
        fail(file, where + "image " + v.imagePath + " is " + std::to_string(full.width) + "x" + std::to_string(full.height) +
                       " but 'w'/'h' say " + std::to_string(W) + "x" + std::to_string(H));
      W = full.width;
      H = full.height;
    }
    Distortion d;
    Camera cam = frameCamera(fr, j, W, H, file, where, d);
    cam.name = v.imagePath;
    if (opt.downscale > 1) cam = cam.downscaled(opt.downscale);
    if (loadImages) {
      Image img = downscale(full, opt.downscale);
      const float bg[3] = {opt.background.x, opt.background.y, opt.background.z};
      v.rgb = compositeRgb(img, bg);
      if (d.any()) v.rgb = undistort(v.rgb, cam, d);
      if (opt.keepAlpha) v.alpha = alphaBytes(img, cam, d);
    }
    if (d.any() && distorted) *distorted = true;
    v.camera = cam;
    views.push_back(std::move(v));
  }
  if (views.empty()) fail(file, "'frames' is empty");
  return views;
}

// ---- COLMAP ----------------------------------------------------------------------------------------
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

const char* kModelNames[] = {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV", "OPENCV_FISHEYE",
                             "FULL_OPENCV", "FOV", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE", "THIN_PRISM_FISHEYE"};
const int kModelParams[] = {3, 4, 4, 5, 8, 8, 12, 5, 4, 5, 12};

template <class T> T readPod(std::ifstream& f, const std::string& file) {
  T v;
  f.read(reinterpret_cast<char*>(&v), sizeof(T));
  if (!f) fail(file, "truncated binary file");
  return v;
}

std::map<int, ColmapCamera> readCamerasBin(const std::string& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) fail(file, "cannot open");
  std::map<int, ColmapCamera> out;
  uint64_t n = readPod<uint64_t>(f, file);
  if (n > 1000000) fail(file, "implausible camera count");
  for (uint64_t i = 0; i < n; ++i) {
    int id = readPod<int32_t>(f, file);
    int model = readPod<int32_t>(f, file);
    if (model < 0 || model > 10) fail(file, "camera " + std::to_string(id) + ": unknown model id " + std::to_string(model));
    ColmapCamera c;
    c.model = kModelNames[model];
    const uint64_t w = readPod<uint64_t>(f, file), h = readPod<uint64_t>(f, file);
    if (w < 1 || h < 1 || w > 32768 || h > 32768)
      fail(file, "camera " + std::to_string(id) + ": size " + std::to_string(w) + "x" + std::to_string(h) + " (1 to 32768 a side)");
    c.width = int(w);
    c.height = int(h);
    for (int k = 0; k < kModelParams[model]; ++k) c.params.push_back(readPod<double>(f, file));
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
    if (!(s >> id >> c.model >> c.width >> c.height)) fail(file, "line " + std::to_string(lineNo) + ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS");
    double p;
    while (s >> p) c.params.push_back(p);
    out[id] = c;
  }
  return out;
}

std::vector<ColmapImage> readImagesBin(const std::string& file) {
  std::ifstream f(file, std::ios::binary);
  if (!f) fail(file, "cannot open");
  std::vector<ColmapImage> out;
  uint64_t n = readPod<uint64_t>(f, file);
  if (n > 10000000) fail(file, "implausible image count");
  for (uint64_t i = 0; i < n; ++i) {
    ColmapImage im;
    readPod<int32_t>(f, file);
    double q[4], t[3];
    for (double& v : q) v = readPod<double>(f, file);
    for (double& v : t) v = readPod<double>(f, file);
    im.q = glm::dquat(q[0], q[1], q[2], q[3]);
    im.t = glm::dvec3(t[0], t[1], t[2]);
    im.camera = readPod<int32_t>(f, file);
    char ch;
    while ((ch = readPod<char>(f, file)) != 0) im.name += ch;
    uint64_t np = readPod<uint64_t>(f, file);
    if (np > (uint64_t(1) << 40)) fail(file, "image " + im.name + ": " + std::to_string(np) + " 2D points, more than a file holds");
    f.seekg(std::streamoff(np * 24), std::ios::cur);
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
  std::ifstream f(file, std::ios::binary);
  if (!f) return;
  std::error_code ec;
  const uint64_t size = fs::file_size(file, ec);
  uint64_t n = readPod<uint64_t>(f, file);
  if (ec || n > size / 43) fail(file, "claims " + std::to_string(n) + " points, more than its " + std::to_string(size) + " bytes hold");
  for (uint64_t i = 0; i < n; ++i) {
    const uint64_t id = readPod<uint64_t>(f, file);
    double x = readPod<double>(f, file), y = readPod<double>(f, file), z = readPod<double>(f, file);
    uint8_t r = readPod<uint8_t>(f, file), g = readPod<uint8_t>(f, file), b = readPod<uint8_t>(f, file);
    readPod<double>(f, file);
    uint64_t track = readPod<uint64_t>(f, file);
    if (track > size / 8) fail(file, "point " + std::to_string(id) + ": a track of " + std::to_string(track) + " entries, longer than the file");
    f.seekg(std::streamoff(track * 8), std::ios::cur);
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
      fail(file, "point " + std::to_string(id) + " has a non-finite coordinate");
    ds.points.push_back(glm::vec3(x, y, z));
    ds.pointColors.push_back(glm::vec3(r, g, b) / 255.0f);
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
    if (c.model == "SIMPLE_PINHOLE") { need(3); cam.fx = cam.fy = float(p[0]); cam.cx = float(p[1]); cam.cy = float(p[2]); }
    else if (c.model == "PINHOLE") { need(4); cam.fx = float(p[0]); cam.fy = float(p[1]); cam.cx = float(p[2]); cam.cy = float(p[3]); }
    else if (c.model == "SIMPLE_RADIAL") { need(4); cam.fx = cam.fy = float(p[0]); cam.cx = float(p[1]); cam.cy = float(p[2]); d.k1 = p[3]; }
    else if (c.model == "RADIAL") { need(5); cam.fx = cam.fy = float(p[0]); cam.cx = float(p[1]); cam.cy = float(p[2]); d.k1 = p[3]; d.k2 = p[4]; }
    else if (c.model == "OPENCV") {
      need(8); cam.fx = float(p[0]); cam.fy = float(p[1]); cam.cx = float(p[2]); cam.cy = float(p[3]);
      d.k1 = p[4]; d.k2 = p[5]; d.p1 = p[6]; d.p2 = p[7];
    } else {
      fail(camFile, "camera model " + c.model + " is not supported (SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV); undistort with colmap image_undistorter");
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
      fail(v.imagePath, "image is " + std::to_string(full.width) + "x" + std::to_string(full.height) + " but " + camFile +
                            " says " + std::to_string(c.width) + "x" + std::to_string(c.height));
    if (opt.downscale > 1) cam = cam.downscaled(opt.downscale);
    const float bg[3] = {opt.background.x, opt.background.y, opt.background.z};
    const Image img = downscale(full, opt.downscale);
    v.rgb = compositeRgb(img, bg);
    if (d.any()) v.rgb = undistort(v.rgb, cam, d);
    if (opt.keepAlpha) v.alpha = alphaBytes(img, cam, d);
    v.camera = cam;
    bool isTest = opt.testEvery > 0 && i % size_t(opt.testEvery) == 0;
    (isTest ? ds.test : ds.train).push_back(std::move(v));
  }
  if (ds.train.empty()) fail(imgFile, "no registered images");
}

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

// Points of a PLY point cloud with x y z (float) and optional red green blue (uchar); other properties skipped.
void readPointCloudPly(const std::string& path, Dataset& ds) {
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(path, "cannot open the point cloud named by 'ply_file_path'");
  std::string line;
  size_t count = 0;
  struct Prop { std::string name; int bytes; };
  std::vector<Prop> props;
  bool binary = false;
  while (std::getline(f, line) && line != "end_header") {
    std::istringstream s(line);
    std::string w, type, name;
    s >> w;
    if (w == "format") { s >> type; binary = type == "binary_little_endian"; }
    else if (w == "element") { s >> type >> count; if (type != "vertex") break; }
    else if (w == "property") {
      s >> type >> name;
      int b = type == "float" || type == "int" || type == "uint" || type == "float32" ? 4 : type == "double" ? 8 :
              type == "uchar" || type == "char" || type == "uint8" ? 1 : type == "ushort" || type == "short" ? 2 : 0;
      if (!b) fail(path, "unsupported PLY property type '" + type + "'");
      props.push_back({name, b});
    }
  }
  if (!binary) fail(path, "only binary_little_endian point clouds are supported");
  std::vector<char> row;
  size_t stride = 0;
  for (auto& p : props) stride += p.bytes;
  std::error_code ec;
  const uint64_t size = fs::file_size(path, ec);
  if (stride == 0 && count > 0) fail(path, "the vertex element has no properties");
  if (ec || (stride && count > size / stride)) fail(path, "claims " + std::to_string(count) + " vertices, more than the file holds");
  row.resize(stride);
  for (size_t i = 0; i < count; ++i) {
    f.read(row.data(), std::streamsize(stride));
    if (!f) fail(path, "truncated point cloud");
    glm::vec3 p(0.0f), c(0.5f);
    size_t off = 0;
    for (auto& pr : props) {
      if (pr.bytes == 4 && (pr.name == "x" || pr.name == "y" || pr.name == "z")) {
        float v;
        std::memcpy(&v, &row[off], 4);
        p[pr.name[0] - 'x'] = v;
      } else if (pr.bytes == 1 && (pr.name == "red" || pr.name == "green" || pr.name == "blue")) {
        c[pr.name == "red" ? 0 : pr.name == "green" ? 1 : 2] = uint8_t(row[off]) / 255.0f;
      }
      off += pr.bytes;
    }
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) fail(path, "vertex " + std::to_string(i) + " has a non-finite coordinate");
    ds.points.push_back(p);
    ds.pointColors.push_back(c);
  }
}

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
    auto views = loadTransforms(p.string(), opt, true, nullptr);
    for (size_t i = 0; i < views.size(); ++i)
      ((opt.testEvery > 0 && i % size_t(opt.testEvery) == 0) ? ds.test : ds.train).push_back(std::move(views[i]));
  } else if (fs::exists(p / "transforms_train.json")) {
    ds.format = "blender";
    ds.train = loadTransforms((p / "transforms_train.json").string(), opt, true, nullptr);
    for (const char* split : {"transforms_test.json", "transforms_val.json"})
      if (fs::exists(p / split)) {
        ds.test = loadTransforms((p / split).string(), opt, opt.loadTestImages, nullptr);
        break;
      }
  } else if (fs::exists(p / "transforms.json")) {
    ds.format = "nerfstudio";
    auto views = loadTransforms((p / "transforms.json").string(), opt, true, nullptr);
    json tj = readJson((p / "transforms.json").string());
    if (tj.contains("ply_file_path") && tj["ply_file_path"].is_string())
      readPointCloudPly((p / tj["ply_file_path"].get<std::string>()).string(), ds);
    for (size_t i = 0; i < views.size(); ++i)
      ((opt.testEvery > 0 && i % size_t(opt.testEvery) == 0) ? ds.test : ds.train).push_back(std::move(views[i]));
    if (ds.train.empty()) std::swap(ds.train, ds.test);
  } else if (fs::exists(p / "sparse")) {
    ds.format = "colmap";
    loadColmap(p, opt, ds);
  } else {
    throw std::runtime_error(path + ": not a dataset (expected transforms_train.json, transforms.json or sparse/0)");
  }
  computeExtent(ds);
  return ds;
}


Camera loadCameraJson(const std::string& path) { return cameraFromJson(readJson(path), path); }

Camera cameraFromJson(const json& j, const std::string& path) {
  if (!j.is_object()) fail(path, "top level must be an object (w, h, fl_x or camera_angle_x, transform_matrix)");
  if (!j.contains("transform_matrix")) fail(path, "missing 'transform_matrix' (camera to world, OpenGL convention as in transforms.json)");
  const double w = number(j, "w", path, ""), h = number(j, "h", path, "");
  if (!(w >= 1 && h >= 1 && w <= 16384 && h <= 16384 && w == std::floor(w) && h == std::floor(h)))
    fail(path, "'w' and 'h' must be whole numbers of pixels in 1..16384");
  Distortion d;
  Camera cam = frameCamera(j, json::object(), int(w), int(h), path, "", d);
  if (d.any()) fail(path, "distortion (k1, k2, p1, p2) is not supported for a query camera: renders are pinhole");
  cam.name = path;
  return cam;
}

json cameraJson(const Camera& c) {
  // OpenCV world->camera back to an OpenGL camera->world: invert, then flip the camera's y and z axes.
  glm::mat4 c2w = glm::inverse(c.viewmat);
  c2w[1] = -c2w[1];
  c2w[2] = -c2w[2];
  json t = json::array();
  for (int r = 0; r < 4; ++r) t.push_back({c2w[0][r], c2w[1][r], c2w[2][r], c2w[3][r]});
  return json{{"w", c.width}, {"h", c.height}, {"fl_x", c.fx}, {"fl_y", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"transform_matrix", t}};
}

}  // namespace splatrel
