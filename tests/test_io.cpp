// Dataset loaders and PLY: real files, round trips, and clear errors on bad input.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "engine/io/base64.h"
#include "engine/io/dataset.h"
#include "engine/io/image_io.h"
#include "engine/io/ply_io.h"
#include "tests/temp_dir.h"
#include "tests/random_scenes.h"
#include "tests/shared_data.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
fs::path tempDir(const std::string& name) { return test::freshTempDir("test_" + name); }
void writeText(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }
std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("Blender transforms load with intrinsics from camera_angle_x", "[io]") {
  REQUIRE_SHARED_DATA(dir, "lego-tiny");
  DatasetOptions o;
  Dataset ds = loadDataset(dir, o);
  CHECK(ds.format == "blender");
  REQUIRE(ds.train.size() == 1);
  REQUIRE(ds.test.size() == 1);
  const Camera& c = ds.train[0].camera;
  CHECK(c.width == 50);
  CHECK(c.height == 50);
  CHECK(c.fx == Approx(0.5 * 50 / std::tan(0.5 * 0.6911112070083618)).epsilon(1e-4));
  CHECK(ds.train[0].rgb.channels == 3);
  // White background: the corner pixel of an RGBA lego view is transparent, hence white.
  CHECK(ds.train[0].rgb.at(0, 0, 0) == Approx(1.0f));
  // One training view: the scene is where its axis passes the origin (in front of it), and the scale is that
  // distance, not the zero spread of a single camera.
  glm::vec3 pc = glm::vec3(c.viewmat * glm::vec4(ds.lookAt, 1.0f));
  CHECK(pc.z > 1.0f);
  CHECK(std::abs(pc.x) < 1e-3f * pc.z);
  CHECK(std::abs(pc.y) < 1e-3f * pc.z);
  CHECK(ds.extent == Approx(1.1f * glm::length(c.center() - ds.lookAt)).epsilon(1e-4));
}

TEST_CASE("COLMAP binary model loads and undistorts SIMPLE_RADIAL", "[io]") {
  REQUIRE_SHARED_DATA(dir, "beer-colmap");
  DatasetOptions o;
  o.downscale = 8;
  Dataset ds = loadDataset(dir, o);
  CHECK(ds.format == "colmap");
  CHECK(ds.train.size() + ds.test.size() == 71);
  CHECK(ds.test.size() == 9);  // every 8th of 71
  CHECK(ds.points.size() == 4414);
  CHECK(ds.train[0].camera.width == 90);
  CHECK(ds.train[0].camera.height == 160);
}

TEST_CASE("bad dataset input gives a clear error naming the file and field", "[io]") {
  fs::path d = tempDir("bad");
  CHECK(errorOf([&] { loadDataset((d / "missing").string(), {}); }).find("not found") != std::string::npos);
  writeText(d / "transforms.json", "{ \"frames\": [ ");
  std::string e = errorOf([&] { loadDataset(d.string(), {}); });
  CHECK(e.find("transforms.json") != std::string::npos);
  CHECK(e.find("malformed JSON") != std::string::npos);
  writeText(d / "transforms.json", R"({"fl_x": 10, "frames": [{"file_path": "a.png"}]})");
  e = errorOf([&] { loadDataset(d.string(), {}); });
  CHECK(e.find("frames[0]") != std::string::npos);
  CHECK(e.find("transform_matrix") != std::string::npos);
  Image img{8, 6, 3, std::vector<float>(8 * 6 * 3, 0.5f)};
  savePng((d / "a.png").string(), img);
  writeText(
      d / "transforms.json",
      R"({"fl_x": 10, "w": 9, "h": 6, "frames": [{"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
  e = errorOf([&] { loadDataset(d.string(), {}); });
  CHECK(e.find("a.png is 8x6") != std::string::npos);
  writeText(
      d / "transforms.json",
      R"({"fl_x": 10, "frames": [{"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]}], "camera_model": "FISHEYE"})");
  e = errorOf([&] { loadDataset(d.string(), {}); });
  CHECK(e.find("camera_model 'FISHEYE'") != std::string::npos);
  fs::remove_all(d);
}

TEST_CASE("PLY round trip keeps every parameter and feature", "[io]") {
  fs::path d = tempDir("ply");
  GaussianModel m = test::randomScene(57, 5, 9);
  writeGaussianPly((d / "a.ply").string(), m, 3);
  int deg = -1;
  GaussianModel r = readGaussianPly((d / "a.ply").string(), &deg);
  CHECK(deg == 3);
  REQUIRE(r.count == m.count);
  REQUIRE(r.featureChannels == 5);
  for (int g = 0; g < kParamGroups; ++g) CHECK(r.data[g] == m.data[g]);
  // Degree 1 keeps 9 f_rest values per Gaussian: 3 * (4 - 1).
  writeGaussianPly((d / "b.ply").string(), m, 1);
  std::ifstream f(d / "b.ply");
  std::string header((std::istreambuf_iterator<char>(f)), {});
  CHECK(header.find("f_rest_8\n") != std::string::npos);
  CHECK(header.find("f_rest_9\n") == std::string::npos);
  GaussianModel bad = m;
  bad.group(ParamGroup::Means)[7] = NAN;
  writeGaussianPly((d / "c.ply").string(), bad, 0);
  CHECK(errorOf([&] { readGaussianPly((d / "c.ply").string()); }).find("means") != std::string::npos);
  // Opacity logits of +-inf (what splat-transform writes for opaque splats) are clamped, NaN is not.
  GaussianModel opaque = m;
  opaque.group(ParamGroup::OpacityLogits)[1] = INFINITY;
  opaque.group(ParamGroup::OpacityLogits)[2] = -INFINITY;
  writeGaussianPly((d / "inf.ply").string(), opaque, 3);
  const GaussianModel ro = readGaussianPly((d / "inf.ply").string());
  CHECK(ro.group(ParamGroup::OpacityLogits)[1] == 20.0f);
  CHECK(ro.group(ParamGroup::OpacityLogits)[2] == -20.0f);
  CHECK(ro.group(ParamGroup::OpacityLogits)[0] == m.group(ParamGroup::OpacityLogits)[0]);
  opaque.group(ParamGroup::OpacityLogits)[1] = NAN;
  writeGaussianPly((d / "nan.ply").string(), opaque, 3);
  CHECK(errorOf([&] { readGaussianPly((d / "nan.ply").string()); }).find("opacity") != std::string::npos);
  // Labels are int32 properties (what plyfile / numpy and viewers read as integers); the reader skips them.
  std::vector<float> ids(m.count), score(m.count);
  for (size_t i = 0; i < m.count; ++i) ids[i] = float(int(i) - 3), score[i] = 0.25f * float(i);
  writeGaussianPly((d / "labels.ply").string(), m, 3, {{"instance_id", ids, true}, {"score", score}});
  const std::string lp = splatrel::readFileBytes((d / "labels.ply").string());
  const size_t end = lp.find("end_header\n");
  REQUIRE(end != std::string::npos);
  CHECK(lp.find("property int instance_id\nproperty float score\nend_header\n") != std::string::npos);
  const size_t body = end + 11, stride = (3 + 3 + 3 + 45 + 1 + 3 + 4 + 5 + 2) * 4;
  REQUIRE(lp.size() == body + m.count * stride);
  for (size_t i : {size_t(0), size_t(4), m.count - 1}) {
    int32_t id;
    float sc;
    std::memcpy(&id, lp.data() + body + i * stride + stride - 8, 4);
    std::memcpy(&sc, lp.data() + body + i * stride + stride - 4, 4);
    CHECK(id == int32_t(i) - 3);
    CHECK(sc == 0.25f * float(i));
  }
  const GaussianModel rl = readGaussianPly((d / "labels.ply").string());
  for (int g = 0; g < kParamGroups; ++g) CHECK(rl.data[g] == m.data[g]);
  // What the reader needs must be float32.
  std::string dbl = lp;
  dbl.replace(dbl.find("property float opacity"), 22, "property int   opacity");
  splatrel::writeFileAtomic((d / "intop.ply").string(), dbl);
  CHECK(errorOf([&] { readGaussianPly((d / "intop.ply").string()); }).find("property 'opacity' is not float32") != std::string::npos);
  // A compressed PLY is named as such.
  std::ofstream((d / "packed.ply").string(), std::ios::binary)
      << "ply\nformat binary_little_endian 1.0\nelement chunk 1\nproperty float min_x\nelement vertex 1\nproperty uint packed_position\n"
         "property uint packed_rotation\nend_header\n"
      << std::string(8, '\0');
  const std::string packed = errorOf([&] { readGaussianPly((d / "packed.ply").string()); });
  CHECK(packed.find("compressed splat PLY") != std::string::npos);
  CHECK(packed.find("packed.ply") != std::string::npos);
  CHECK(packed.find("npx @playcanvas/splat-transform") != std::string::npos);
  // The other splat formats are named, with the command that converts them.
  const std::pair<const char*, std::string> others[] = {{"a.spz", std::string("\x1f\x8b\x08\x00", 4) + "rest"},
                                                        {"b.sog", std::string("PK\x03\x04", 4) + "zip"},
                                                        {"gz.bin", std::string("\x1f\x8b\x08\x00", 4)},
                                                        {"c.ksplat", "xxxx"},
                                                        {"d.splat", std::string(32, '\0')}};
  for (const auto& [name, bytes] : others) {
    std::ofstream((d / name).string(), std::ios::binary) << bytes;
    const std::string e = errorOf([&] { readGaussianPly((d / name).string()); });
    INFO(name << ": " << e);
    CHECK(e.find((d / name).string() + ": a .") != std::string::npos);
    CHECK(e.find("npx @playcanvas/splat-transform " + (d / name).string() + " OUT.ply") != std::string::npos);
  }
  std::ofstream((d / "text.txt").string()) << "hello";
  CHECK(errorOf([&] { readGaussianPly((d / "text.txt").string()); }).find("not a PLY file") != std::string::npos);
  fs::remove_all(d);
}

TEST_CASE("camera JSON: a camera written by cameraJson reads back, bad files name the field", "[io]") {
  fs::path dir = test::freshTempDir("camera_json");
  Camera c;
  c.width = 64;
  c.height = 48;
  c.fx = 70.5f;
  c.fy = 71.25f;
  c.cx = 31.0f;
  c.cy = 25.5f;
  c.viewmat =
      glm::inverse(glm::mat4(glm::vec4(0.8f, 0.6f, 0, 0), glm::vec4(-0.6f, 0.8f, 0, 0), glm::vec4(0, 0, 1, 0), glm::vec4(1, 2, 3, 1)));
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  Camera r = loadCameraJson(write("cam.json", cameraJson(c).dump()));
  CHECK(r.width == 64);
  CHECK(r.height == 48);
  CHECK(r.fx == c.fx);
  CHECK(r.cy == c.cy);
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 4; ++k) CHECK(r.viewmat[i][k] == Approx(c.viewmat[i][k]).margin(1e-5));
  CHECK(glm::length(r.center() - glm::vec3(1, 2, 3)) < 1e-5f);
  // Blender style: camera_angle_x.
  Camera b = loadCameraJson(
      write("blender.json",
            R"({"w": 100, "h": 50, "camera_angle_x": 1.5707963, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,4],[0,0,0,1]]})"));
  CHECK(b.fx == Approx(50.0f));
  CHECK(b.cx == 50.0f);
  struct Bad {
    std::string text, message;
  };
  for (const Bad& x :
       {Bad{"[1, 2]", "top level must be an object"}, Bad{"{\"w\": 10", "malformed JSON"},
        Bad{R"({"w": 10, "h": 10, "fl_x": 5})", "missing 'transform_matrix'"},
        Bad{R"({"h": 10, "fl_x": 5, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]})", "missing field 'w'"},
        Bad{R"({"w": 0, "h": 10, "fl_x": 5, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]})", "'w' and 'h' must be whole numbers"},
        Bad{R"({"w": 10, "h": 10, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]})", "no intrinsics"},
        Bad{R"({"w": 10, "h": 10, "fl_x": "x", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]})", "field 'fl_x' is not a number"},
        Bad{R"({"w": 10, "h": 10, "fl_x": 5, "k1": 0.1, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0]]})", "distortion"},
        Bad{R"({"w": 10, "h": 10, "fl_x": 5, "transform_matrix": [[1,0,0,0],[0,1,0],[0,0,1,0]]})", "row 1 must have 4 numbers"}}) {
    const std::string path = write("bad.json", x.text);
    INFO(x.text);
    CHECK_THROWS_WITH(loadCameraJson(path), Catch::Contains(path) && Catch::Contains(x.message));
  }
  fs::remove_all(dir);
}

TEST_CASE("nerfstudio: the point cloud named by ply_file_path loads with its colors, and RGBA alpha is kept when asked", "[io]") {
  fs::path d = tempDir("ply_points");
  Image img{4, 3, 4, std::vector<float>(4 * 3 * 4, 1.0f)};
  img.at(1, 2, 3) = 0.0f;  // one see-through pixel
  savePng((d / "a.png").string(), img);
  std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  const float xyz[2][3] = {{0.5f, -1, 2}, {3, 4, 5}};
  const unsigned char rgb[2][3] = {{255, 0, 51}, {0, 255, 0}};
  for (int i = 0; i < 2; ++i) {
    ply.append(reinterpret_cast<const char*>(xyz[i]), 12);
    ply.append(reinterpret_cast<const char*>(rgb[i]), 3);
  }
  std::ofstream(d / "points.ply", std::ios::binary) << ply;
  writeText(
      d / "transforms.json",
      R"({"fl_x": 4, "w": 4, "h": 3, "ply_file_path": "points.ply", "frames": [{"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,0,1]]}]})");
  DatasetOptions o;
  o.testEvery = 0;
  o.keepAlpha = true;
  const Dataset ds = loadDataset(d.string(), o);
  REQUIRE(ds.points.size() == 2);
  CHECK(ds.points[1] == glm::vec3(3, 4, 5));
  CHECK(ds.pointColors[0].z == Approx(0.2f));
  REQUIRE(ds.train.size() == 1);
  REQUIRE(ds.train[0].alpha.size() == 12);
  CHECK(int(ds.train[0].alpha[2 * 4 + 1]) == 0);
  CHECK(int(ds.train[0].alpha[0]) == 255);
  o.keepAlpha = false;
  CHECK(loadDataset(d.string(), o).train[0].alpha.empty());
  // A count the file cannot hold, and a NaN coordinate, are refused naming the file.
  std::string big = ply;
  big.replace(big.find("vertex 2"), 8, "vertex 99999999");
  std::ofstream(d / "points.ply", std::ios::binary | std::ios::trunc) << big;
  CHECK(errorOf([&] { loadDataset(d.string(), o); }).find("points.ply: claims 99999999 vertices") != std::string::npos);
  std::string nan = ply;
  const float q = std::nanf("");
  nan.replace(nan.size() - 15, 4, reinterpret_cast<const char*>(&q), 4);
  std::ofstream(d / "points.ply", std::ios::binary | std::ios::trunc) << nan;
  CHECK(errorOf([&] { loadDataset(d.string(), o); }).find("vertex 1 has a non-finite coordinate") != std::string::npos);
  fs::remove_all(d);
}

TEST_CASE("base64: the RFC 4648 test vectors and every byte value", "[io]") {
  const std::pair<const char*, const char*> vectors[] = {
      {"", ""}, {"f", "Zg=="}, {"fo", "Zm8="}, {"foo", "Zm9v"}, {"foob", "Zm9vYg=="}, {"fooba", "Zm9vYmE="}, {"foobar", "Zm9vYmFy"}};
  for (const auto& [in, out] : vectors) CHECK(splatrel::base64Encode(in) == out);
  std::string all;
  for (int b = 0; b < 256; ++b) all += char(b);
  const std::string e = splatrel::base64Encode(all);
  CHECK(e.size() == 344);
  CHECK(e.rfind("AAECAwQFBgcICQ", 0) == 0);
  CHECK(e.substr(e.size() - 8) == "/P3+/w==");
}
