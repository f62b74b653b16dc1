// The frames of a transforms file (Blender's transforms_*.json, nerfstudio's transforms.json; the readers are
// dataset_blender.cpp and dataset_nerfstudio.cpp) and the query camera JSON written in the same form.
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "engine/io/dataset.h"
#include "engine/io/dataset_readers.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace datasets {

json readJson(const std::string& path) {
  std::ifstream f(path);
  if (!f) fail(path, "cannot open");
  try {
    return json::parse(f);
  } catch (const json::exception& e) {  // parse errors, and numbers out of range ("1e400")
    fail(path, std::string("malformed JSON: ") + e.what());
  }
}

namespace {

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

}  // namespace

// Blender (camera_angle_x) and nerfstudio (fl_x, ...) frames of one transforms file.
std::vector<View> loadTransforms(const std::string& file, const DatasetOptions& opt, bool loadImages) {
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
    if (loadImages) setViewImage(v, full, cam, d, opt);
    v.camera = cam;
    views.push_back(std::move(v));
  }
  if (views.empty()) fail(file, "'frames' is empty");
  return views;
}

}  // namespace datasets

using datasets::fail;
using datasets::frameCamera;
using datasets::number;
using datasets::readJson;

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
