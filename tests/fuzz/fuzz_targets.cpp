#include "tests/fuzz/fuzz_targets.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <new>
#include <sstream>
#include <stdexcept>
#include <typeinfo>

#include <unistd.h>

#include "engine/io/base64.h"
#include "engine/io/checkpoint.h"
#include "engine/io/dataset.h"
#include "engine/io/image_io.h"
#include "engine/io/ply_io.h"
#include "engine/raster/gaussian_model.h"
#include "engine/scene/scene_mesh.h"
#include "fields/field_decoders.h"
#include "fields/supervision/mask_io.h"
#include "fields/supervision/relationship_store.h"
#include "fields/supervision/text_encoder.h"
#include "tests/coco_rle.h"
#include "tools/http_server.h"
#include "tools/run_files.h"

namespace splatrel::fuzz {

namespace fs = std::filesystem;

namespace {
std::string readAll(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}
void writeAll(const std::string& path, const std::string& bytes) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), std::streamsize(bytes.size()));
}
using test::cocoCountsString;
void tinyImages(const std::string& dir, std::initializer_list<const char*> names) {
  Image im{4, 4, 3, std::vector<float>(48, 0.5f)};
  for (const char* n : names) {
    fs::create_directories((fs::path(dir) / n).parent_path());
    savePng((fs::path(dir) / n).string(), im);
  }
}
// The bytes a project writer leaves in a file (the seeds are what the project itself writes).
std::string writtenBy(const std::string& ext, const std::function<void(const std::string&)>& write) {
  const std::string p = (fs::temp_directory_path() / ("splatrel_fuzz_seed_" + std::to_string(::getpid()) + ext)).string();
  write(p);
  std::string bytes = readAll(p);
  fs::remove(p);
  return bytes;
}
template <class T>
void putPod(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof v);
}

GaussianModel smallModel(uint32_t channels) {
  GaussianModel m;
  m.featureChannels = channels;
  m.resize(3);
  for (int g = 0; g < kParamGroups; ++g)
    for (size_t k = 0; k < m.data[size_t(g)].size(); ++k) m.data[size_t(g)][k] = 0.1f * float(k % 7) - 0.2f;
  return m;
}

const char* kPose = R"([[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,0,1]])";

// One triangle (3 float positions, 3 uint16 indices + 2 pad bytes), one classed node; `buffer` is the buffer's
// JSON (a data URI, or none in a .glb).
std::string triangleBytes() {
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const uint16_t idx[4] = {0, 1, 2, 0};
  std::string buf(reinterpret_cast<const char*>(pos), 36);
  buf.append(reinterpret_cast<const char*>(idx), 8);
  return buf;
}
std::string triangleGltfJson(const std::string& buffer) {
  return std::string(R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 1]}],
 "nodes": [{"name": "tri", "mesh": 0, "extras": {"class": "tile"}, "translation": [0, 0, 1]},
           {"name": "cam", "camera": 0, "children": []}],
 "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}}],
 "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
 "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.2, 0.1, 1]}}],
 "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
               {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}],
 "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 6}],
 "buffers": [)") +
         buffer + "]}\n";
}
std::string minimalGltf() {
  return triangleGltfJson(R"({"byteLength": 44, "uri": "data:application/octet-stream;base64,)" + base64Encode(triangleBytes()) + "\"}");
}
// The same as a binary glTF: a 12-byte header, a JSON chunk and a BIN chunk, each padded to 4 bytes.
std::string minimalGlb() {
  std::string json = triangleGltfJson(R"({"byteLength": 44})"), bin = triangleBytes();
  while (json.size() % 4) json += ' ';
  std::string s = "glTF";
  putPod<uint32_t>(s, 2);
  putPod<uint32_t>(s, uint32_t(12 + 8 + json.size() + 8 + bin.size()));
  putPod<uint32_t>(s, uint32_t(json.size()));
  putPod<uint32_t>(s, 0x4E4F534Au);  // "JSON"
  s += json;
  putPod<uint32_t>(s, uint32_t(bin.size()));
  putPod<uint32_t>(s, 0x004E4942u);  // "BIN\0"
  s += bin;
  return s;
}

// COLMAP's binary model (the format of colmap/src/colmap/scene/reconstruction_io.cc): two cameras, two images
// with a 2D point each, two points with tracks.
std::map<std::string, std::string> colmapBinaryModel() {
  std::string cams, imgs, pts;
  putPod<uint64_t>(cams, 2);
  putPod<int32_t>(cams, 1), putPod<int32_t>(cams, 1), putPod<uint64_t>(cams, 4), putPod<uint64_t>(cams, 4);  // PINHOLE
  for (double v : {4.0, 4.0, 2.0, 2.0}) putPod<double>(cams, v);
  putPod<int32_t>(cams, 2), putPod<int32_t>(cams, 2), putPod<uint64_t>(cams, 4), putPod<uint64_t>(cams, 4);  // SIMPLE_RADIAL
  for (double v : {4.0, 2.0, 2.0, 0.01}) putPod<double>(cams, v);
  putPod<uint64_t>(imgs, 2);
  const double poses[2][7] = {{1, 0, 0, 0, 0, 0, 2}, {0.9, 0.1, 0, 0, 0.1, 0, 2}};
  for (int i = 0; i < 2; ++i) {
    putPod<int32_t>(imgs, i + 1);
    for (double v : poses[i]) putPod<double>(imgs, v);
    putPod<int32_t>(imgs, i + 1);
    imgs += i ? "b.png" : "a.png";
    imgs += '\0';
    putPod<uint64_t>(imgs, 1);
    putPod<double>(imgs, 1.5), putPod<double>(imgs, 2.5), putPod<int64_t>(imgs, i + 1);
  }
  putPod<uint64_t>(pts, 2);
  for (int i = 0; i < 2; ++i) {
    putPod<uint64_t>(pts, uint64_t(i + 1));
    for (double v : {0.1 * i, 0.2, 0.3}) putPod<double>(pts, v);
    for (uint8_t c : {uint8_t(255), uint8_t(i * 100), uint8_t(0)}) putPod<uint8_t>(pts, c);
    putPod<double>(pts, 0.5);
    putPod<uint64_t>(pts, 1);
    putPod<int32_t>(pts, i + 1), putPod<int32_t>(pts, 0);
  }
  return {{"cameras.bin", cams}, {"images.bin", imgs}, {"points3D.bin", pts}};
}

// A binary point-cloud PLY with positions and colors (what nerfstudio's ply_file_path names).
std::string pointCloudPly() {
  std::string s =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float nx\nend_header\n";
  for (int i = 0; i < 3; ++i) {
    for (float v : {0.1f * float(i), -0.2f, 0.3f}) putPod<float>(s, v);
    for (uint8_t c : {uint8_t(10 * i), uint8_t(200), uint8_t(7)}) putPod<uint8_t>(s, c);
    putPod<float>(s, 1.0f);
  }
  return s;
}

FieldDecoders smallDecoders() {
  FieldDecoders d;
  d.encoderId = "hash-8";
  d.textDim = 8;
  d.channels = 2;
  d.center = glm::vec3(0.1f, 0.2f, 0.3f);
  d.extent = 2.0f;
  d.relationBasis = Eigen::MatrixXf::Identity(3, 8);
  d.relation = Mlp({10, 4, 3}, 1);
  d.instance = Mlp({2, 3}, 2);
  d.semanticBasis = Eigen::MatrixXf::Identity(2, 8);
  d.semantic = Mlp({2, 4, 2}, 3);
  d.vocabulary = {"none", "standing on"};
  d.vocabularyCoords = Eigen::MatrixXf::Identity(3, 2);
  return d;
}

std::vector<FuzzTarget> makeTargets() {
  std::vector<FuzzTarget> t;
  t.push_back({"gltf", "scene.gltf", [](const std::string&) {}, [](const std::string& dir) { loadGltfScene(dir + "/scene.gltf"); },
               [] {
                 return std::vector<std::string>{minimalGltf(), readAll(std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/office.gltf")};
               }});
  t.push_back(
      {"gaussian_ply", "point_cloud.ply", [](const std::string&) {},
       [](const std::string& dir) { readGaussianPly(dir + "/point_cloud.ply"); },
       [] { return std::vector<std::string>{writtenBy(".ply", [](const std::string& p) { writeGaussianPly(p, smallModel(2), 1); })}; }});
  auto datasetRead = [](const std::string& dir) {
    DatasetOptions o;
    o.testEvery = 0;
    loadDataset(dir, o);
  };
  t.push_back({"transforms_nerfstudio", "transforms.json",
               [](const std::string& dir) {
                 tinyImages(dir, {"images/a.png", "images/b.png"});
               },
               datasetRead,
               [] {
                 return std::vector<std::string>{std::string(R"({"fl_x": 4, "fl_y": 4, "cx": 2, "cy": 2, "w": 4, "h": 4, "k1": 0.01,
 "frames": [{"file_path": "images/a.png", "transform_matrix": )") +
                                                 kPose + R"(},
            {"file_path": "images/b.png", "fl_x": 5, "transform_matrix": [[0,0,1,2],[0,1,0,0],[-1,0,0,0],[0,0,0,1]]}]})"};
               }});
  t.push_back({"transforms_blender", "transforms_train.json", [](const std::string& dir) { tinyImages(dir, {"train/a.png"}); }, datasetRead,
               [] {
                 return std::vector<std::string>{
                     std::string(R"({"camera_angle_x": 0.69, "frames": [{"file_path": "./train/a", "transform_matrix": )") + kPose + "}]}"};
               }});
  // COLMAP text: one file fuzzed, the other two valid.
  const std::map<std::string, std::string> colmap = {
      {"cameras.txt", "# Camera list\n1 PINHOLE 4 4 4 4 2 2\n2 SIMPLE_RADIAL 4 4 4 2 2 0.01\n"},
      {"images.txt", "# Image list\n1 1 0 0 0 0 0 2 1 a.png\n1 1 1\n2 0.9 0.1 0 0 0.1 0 2 2 b.png\n\n"},
      {"points3D.txt", "# 3D points\n1 0 0 0 255 0 0 0.5 1 0\n2 0.5 0.5 0.5 0 255 0 0.2 1 0 2 0\n"}};
  for (const auto& entry : colmap) {
    const std::string name = entry.first, seed = entry.second;  // (clang 14 captures no structured bindings)
    t.push_back({"colmap_" + name.substr(0, name.find('.')), "sparse/0/" + name,
                 [colmap, name](const std::string& dir) {
                   tinyImages(dir, {"images/a.png", "images/b.png"});
                   for (const auto& [other, text] : colmap)
                     if (other != name) writeAll(dir + "/sparse/0/" + other, text);
                 },
                 datasetRead, [seed] { return std::vector<std::string>{seed}; }});
  }
  t.push_back({"camera_json", "camera.json", [](const std::string&) {},
               [](const std::string& dir) { loadCameraJson(dir + "/camera.json"); },
               [] {
                 return std::vector<std::string>{
                     std::string(R"({"w": 64, "h": 48, "fl_x": 50, "cx": 32, "cy": 24, "transform_matrix": )") + kPose + "}",
                     std::string(R"({"w": 64, "h": 64, "camera_angle_x": 0.8, "transform_matrix": )") + kPose + "}"};
               }});
  t.push_back({"masks_png", "masks.png", [](const std::string&) {}, [](const std::string& dir) { loadMasks(dir + "/masks.png", 8, 8); },
               [] {
                 std::vector<uint16_t> ids(64);
                 for (size_t i = 0; i < ids.size(); ++i) ids[i] = uint16_t((i / 8) % 4 + (i % 8 > 5 ? 300 : 0));
                 return std::vector<std::string>{writtenBy(".png", [&](const std::string& p) { savePng16(p, 8, 8, 1, ids); })};
               }});
  t.push_back({"masks_sam_json", "masks.json", [](const std::string&) {},
               [](const std::string& dir) { loadMasks(dir + "/masks.json", 8, 8); },
               [] {
                 return std::vector<std::string>{R"([{"segmentation": {"size": [8, 8], "counts": [10, 5, 49]}, "area": 5},
 {"segmentation": {"size": [8, 8], "counts": ")" +
                                                 cocoCountsString({3, 7, 20, 4, 30}) + R"("}, "area": 11}])"};
               }});
  t.push_back({"relationship_store", "store.bin", [](const std::string&) {},
               [](const std::string& dir) { RelationshipStore::load(dir + "/store.bin"); },
               [] {
                 HashTextEncoder enc(64);
                 RelationshipStoreBuilder b(enc, 2);
                 std::vector<uint16_t> marks(64);
                 for (size_t i = 0; i < marks.size(); ++i) marks[i] = uint16_t(i % 8 < 4 ? 1 : 2);
                 b.addImage(8, 8, marks, {MarkRelation{1, 2, {"standing on"}}, MarkRelation{2, 1, {"bigger than", "close by"}}},
                            {{1, "cup"}, {2, "table"}});
                 return std::vector<std::string>{writtenBy(".bin", [&](const std::string& p) { b.finish().save(p); })};
               }});
  t.push_back({"glb", "scene.glb", [](const std::string&) {}, [](const std::string& dir) { loadGltfScene(dir + "/scene.glb"); },
               [] { return std::vector<std::string>{minimalGlb()}; }});
  const auto colmapBin = colmapBinaryModel();
  for (const auto& entry : colmapBin) {
    const std::string name = entry.first, seed = entry.second;
    t.push_back({"colmap_" + name.substr(0, name.find('.')) + "_bin", "sparse/0/" + name,
                 [colmapBin, name](const std::string& dir) {
                   tinyImages(dir, {"images/a.png", "images/b.png"});
                   for (const auto& [other, bytes] : colmapBin)
                     if (other != name) writeAll(dir + "/sparse/0/" + other, bytes);
                 },
                 datasetRead, [seed] { return std::vector<std::string>{seed}; }});
  }
  // The viewer's request heads (tools/http_server.h): parsed or refused with a status, the Range rule on what parsed.
  t.push_back({"http_request_head", "head.txt", [](const std::string&) {},
               [](const std::string& dir) {
                 const std::string head = readAll(dir + "/head.txt");
                 HttpRequest req;
                 std::string error;
                 const int status = parseRequestHead(head, HttpLimits{}, req, error);
                 if (status != 0) throw std::runtime_error(dir + "/head.txt: " + std::to_string(status) + " " + error);
                 uint64_t first = 0, last = 0;
                 if (parseByteRange(req.header("range"), 1000, first, last) == 206 && (first > last || last >= 1000))
                   throw std::logic_error("a byte range outside the body");
                 (void)httpErrorJson(400, req.path + error);
               },
               [] {
                 return std::vector<std::string>{"GET /run/a%20b.json?x=1 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nRange: bytes=10-20\r\n\r\n",
                                                 "POST /api/query HTTP/1.1\r\nHost: localhost:8080\r\nContent-Type: application/json\r\n"
                                                 "Content-Length: 12\r\nOrigin: http://localhost:8080\r\n\r\n",
                                                 "GET / HTTP/1.0\n\n"};
               }});
  // The reader alone (loadDataset reaches it through ply_file_path): the images around it cost more than it.
  t.push_back({"point_cloud_ply", "points.ply", [](const std::string&) {},
               [](const std::string& dir) {
                 Dataset ds;
                 readPointCloudPly(dir + "/points.ply", ds);
               },
               [] { return std::vector<std::string>{pointCloudPly()}; }});
  t.push_back({"checkpoint", "checkpoint.bin", [](const std::string&) {},
               [](const std::string& dir) { readCheckpoint(dir + "/checkpoint.bin"); },
               [] {
                 const GaussianModel m = smallModel(2);
                 AdamMoments mom;
                 for (int g = 0; g < kParamGroups; ++g) mom[size_t(g)][0] = mom[size_t(g)][1] = m.data[size_t(g)];
                 auto write = [&](const AdamMoments& moments, const std::string& objective) {
                   return writtenBy(".bin", [&](const std::string& p) {
                     CheckpointSections sections;
                     sections.objective = objective;
                     writeCheckpoint(p, 40, m, moments, {0.5f, 0, 2}, {3, 0, 1}, sections);
                   });
                 };
                 // With every optional section (appearance, 3D filter, learned background).
                 const std::string sections = writtenBy(".bin", [&](const std::string& p) {
                   writeCheckpoint(p, 40, m, mom, {0.5f, 0, 2}, {3, 0, 1},
                                   CheckpointSections{"", "appearance bytes", {0.1f, 0.2f}, std::string(44, '\0')});
                 });
                 return std::vector<std::string>{write(mom, "field state"), write(AdamMoments{}, ""), sections};
               }});
  t.push_back({"fields_bin", "fields.bin", [](const std::string&) {},
               [](const std::string& dir) { FieldDecoders::load(dir + "/fields.bin"); },
               [] {
                 FieldDecoders d = smallDecoders();
                 std::vector<std::string> seeds{writtenBy(".bin", [&](const std::string& p) { d.save(p); })};
                 d.projection = Eigen::MatrixXf::Constant(3, 4, 0.25f);  // the conditioned design
                 d.relation = Mlp({10, 4, 4}, 1);
                 seeds.push_back(writtenBy(".bin", [&](const std::string& p) { d.save(p); }));
                 return seeds;
               }});
  t.push_back({"run_config", "config.json", [](const std::string& dir) { writeGaussianPly(dir + "/point_cloud.ply", smallModel(2), 1); },
               [](const std::string& dir) { loadRun(dir); },
               [] {
                 FitCommandOptions o;
                 o.fields.enabled = true;
                 nlohmann::json j = options::toJson(fitCommandTable(), o);
                 j["data"] = "scenes/office";
                 return std::vector<std::string>{j.dump(2)};
               }});
  return t;
}
}  // namespace

const std::vector<FuzzTarget>& fuzzTargets() {
  static const std::vector<FuzzTarget> t = makeTargets();
  return t;
}

const FuzzTarget& fuzzTarget(const std::string& name) {
  std::string names;
  for (const auto& t : fuzzTargets()) {
    if (t.name == name) return t;
    names += " " + t.name;
  }
  throw std::runtime_error("no fuzz target '" + name + "'; the targets:" + names);
}

std::string runFuzzInput(const FuzzTarget& t, const std::string& dir, const std::string& bytes, bool* refused) {
  const std::string file = dir + "/" + t.file;
  writeAll(file, bytes);
  if (refused) *refused = true;
  try {
    t.read(dir);
    if (refused) *refused = false;
  } catch (const std::runtime_error& e) {
    // Refused: the message must name the file (or, for a folder reader, the folder).
    const std::string what = e.what();
    if (what.find(fs::path(file).filename().string()) == std::string::npos && what.find(dir) == std::string::npos)
      return std::string("refused without naming the file: ") + what;
  } catch (const std::bad_alloc&) {
    return "std::bad_alloc: a size field was believed";
  } catch (const std::exception& e) {
    return std::string("raw ") + typeid(e).name() + ": " + e.what();
  }
  return "";
}

std::string mutate(const std::string& seed, uint64_t& rng) {
  auto next = [&rng] {
    rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
    return rng;
  };
  std::string s = seed;
  const int edits = 1 + int(next() % 4);
  for (int e = 0; e < edits; ++e) {
    const size_t n = s.size();
    switch (next() % 8) {
      case 0:  // flip a bit
        if (n) s[next() % n] ^= char(1u << (next() % 8));
        break;
      case 1:  // set a byte to an edge value
        if (n) s[next() % n] = char("\x00\xff\x7f\x80"[next() % 4]);
        break;
      case 2:  // truncate
        if (n) s.resize(next() % n);
        break;
      case 3: {  // duplicate a chunk
        if (!n) break;
        const size_t a = next() % n, len = std::min<size_t>(n - a, 1 + next() % 64);
        s.insert(next() % (n + 1), s.substr(a, len));
        break;
      }
      case 4: {  // insert random bytes
        std::string r(1 + next() % 8, '\0');
        for (char& c : r) c = char(next());
        s.insert(n ? next() % (n + 1) : 0, r);
        break;
      }
      case 5:
      case 6: {  // a number in text replaced by an extreme one
        static const char* extremes[] = {"-1",     "0",          "4294967296", "1e308", "-1e308", "nan", "18446744073709551615",
                                         "1e-320", "2147483647", "65536"};
        std::vector<size_t> starts;
        for (size_t i = 0; i < n; ++i)
          if ((s[i] >= '0' && s[i] <= '9') && (i == 0 || !(s[i - 1] >= '0' && s[i - 1] <= '9'))) starts.push_back(i);
        if (starts.empty()) break;
        const size_t a = starts[next() % starts.size()];
        size_t b = a;
        while (b < n && ((s[b] >= '0' && s[b] <= '9') || s[b] == '.' || s[b] == 'e' || s[b] == '-')) ++b;
        s.replace(a, b - a, extremes[next() % 10]);
        break;
      }
      default: {  // overwrite 4 bytes with an extreme 32-bit value (binary size fields)
        if (n < 4) break;
        static const uint32_t values[] = {0u, 0xFFFFFFFFu, 0x7FFFFFFFu, 0x80000000u, 1000000000u, 65536u};
        const uint32_t v = values[next() % 6];
        std::memcpy(&s[next() % (n - 3)], &v, 4);
        break;
      }
    }
  }
  return s;
}

}  // namespace splatrel::fuzz
