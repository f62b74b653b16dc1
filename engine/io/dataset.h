#pragma once
// Posed image datasets (Blender, nerfstudio, COLMAP) read into views with cameras, images and an optional point
// cloud.
#include <glm/glm.hpp>
#include <nlohmann/json_fwd.hpp>

#include <string>
#include <vector>

#include "engine/io/image_io.h"
#include "engine/raster/camera.h"

namespace splatrel {

// How to read a dataset folder.
struct DatasetOptions {
  int downscale = 1;           // integer image downscale
  glm::vec3 background{1.0f};  // RGBA images are composited over this color
  int testEvery = 8;           // nerfstudio / COLMAP: every Nth image is held out (0 = none)
  bool loadTestImages = true;  // false: test cameras only (render)
  bool keepAlpha = false;      // keep RGBA images' alpha (View::alpha): a fit with random backgrounds
};

// One posed image.
struct View {
  Camera camera;
  std::string imagePath;
  Image rgb;                   // composited RGB at the camera's resolution
  std::vector<uint8_t> alpha;  // with DatasetOptions::keepAlpha and an image with alpha: its alpha (0..255); else empty
  bool alphaChannel = false;   // the image file has an alpha channel (RGBA, gray + alpha), kept or not
};

// Posed training and held-out views, plus an optional sparse point cloud for initialization.
struct Dataset {
  std::string root;
  std::string format;  // "blender", "nerfstudio", "colmap"
  std::vector<View> train, test;
  std::vector<glm::vec3> points, pointColors;
  // Center and radius of the training cameras (x 1.1), the scale for learning rates and densification.
  glm::vec3 center{0.0f};
  float extent = 1.0f;
  // The point the training cameras look at (least-squares meeting point of their optical axes).
  glm::vec3 lookAt{0.0f};
};

// Loads `path`: a folder with transforms_train.json (Blender), transforms.json (nerfstudio), or sparse/0 (COLMAP
// text or binary), or a transforms file itself. Throws with the file and field on any bad input.
Dataset loadDataset(const std::string& path, const DatasetOptions& opt);

// Appends the points (and colors; 0.5 gray without them) of a binary little-endian PLY point cloud with float
// x y z and optional uchar red green blue to ds.points / ds.pointColors (nerfstudio's ply_file_path). Throws naming
// the file.
void readPointCloudPly(const std::string& path, Dataset& ds);

// One camera from a JSON file: a transforms.json frame with its intrinsics, {"w", "h", "fl_x" [, "fl_y", "cx",
// "cy"] or "camera_angle_x", "transform_matrix" (camera to world, OpenGL convention)}; clear errors naming the file
// and the field. cameraJson writes a camera in that form.
Camera loadCameraJson(const std::string& path);
// The same from a parsed object; `where` names it in errors (a file, or an HTTP request's field).
Camera cameraFromJson(const nlohmann::json& j, const std::string& where);
nlohmann::json cameraJson(const Camera& camera);

// Undistortion of pinhole-family models; identity when all coefficients are zero.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
  bool any() const { return k1 != 0 || k2 != 0 || p1 != 0 || p2 != 0; }
};
// Resamples `img` (taken by `cam` with distortion d) to the ideal pinhole image of the same intrinsics.
Image undistort(const Image& img, const Camera& cam, const Distortion& d);

}  // namespace splatrel
