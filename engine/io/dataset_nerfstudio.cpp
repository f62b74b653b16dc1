// nerfstudio datasets: transforms.json (every testEvery-th frame held out) and the point cloud its ply_file_path
// names.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <utility>

#include "engine/io/dataset.h"
#include "engine/io/dataset_readers.h"
#include "engine/io/byte_io.h"
#include "engine/io/image_io.h"
#include "engine/io/ply_header.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace datasets {

namespace {
void splitHeldOut(std::vector<View>& views, const DatasetOptions& opt, Dataset& ds) {
  for (size_t i = 0; i < views.size(); ++i) (heldOut(i, opt) ? ds.test : ds.train).push_back(std::move(views[i]));
}
}  // namespace

void loadNerfstudioFile(const std::string& file, const DatasetOptions& opt, Dataset& ds) {
  auto views = loadTransforms(file, opt, true);
  splitHeldOut(views, opt, ds);
}

void loadNerfstudio(const fs::path& p, const DatasetOptions& opt, Dataset& ds) {
  auto views = loadTransforms((p / "transforms.json").string(), opt, true);
  json tj = readJson((p / "transforms.json").string());
  if (tj.contains("ply_file_path") && tj["ply_file_path"].is_string())
    readPointCloudPly((p / tj["ply_file_path"].get<std::string>()).string(), ds);
  splitHeldOut(views, opt, ds);
  if (ds.train.empty()) std::swap(ds.train, ds.test);
}

}  // namespace datasets

// Points of a PLY point cloud with x y z (float) and optional red green blue (uchar); other properties skipped.
void readPointCloudPly(const std::string& path, Dataset& ds) {
  using datasets::fail;
  std::string bytes;
  try {
    bytes = readFileBytes(path);
  } catch (const std::exception&) {
    fail(path, "cannot open the point cloud named by 'ply_file_path'");
  }
  const ply::Header header = ply::readHeader(bytes, path, false);
  const ply::Element* vertex = header.find("vertex");
  if (vertex)
    for (const auto& p : vertex->properties)
      if (!p.bytes) fail(path, "unsupported PLY property type '" + p.type + "'");
  if (header.format != "binary_little_endian") fail(path, "only binary_little_endian point clouds are supported");
  if (!vertex) {
    for (const auto& e : header.elements)
      if (e.count > 0) fail(path, "has no vertex element (its element '" + e.name + "' has rows)");
    return;  // nothing with rows: no points
  }
  const size_t count = vertex->count;
  const size_t stride = vertex->rowBytes();
  const uint64_t size = header.streamSize;
  if (stride == 0 && count > 0) fail(path, "the vertex element has no properties");
  if (stride && count > size / stride) fail(path, "claims " + std::to_string(count) + " vertices, more than the file holds");
  ByteReader in(bytes, path, size_t(header.dataOffset + header.offsetOf(*vertex, path)));
  for (size_t i = 0; i < count; ++i) {
    const char* row = in.view(stride, "the point cloud's vertex " + std::to_string(i));
    glm::vec3 p(0.0f), c(0.5f);
    for (const auto& pr : vertex->properties) {
      if (pr.bytes == 4 && (pr.name == "x" || pr.name == "y" || pr.name == "z")) {
        float v;
        std::memcpy(&v, &row[pr.offset], 4);
        p[pr.name[0] - 'x'] = v;
      } else if (pr.bytes == 1 && (pr.name == "red" || pr.name == "green" || pr.name == "blue")) {
        c[pr.name == "red" ? 0 : pr.name == "green" ? 1 : 2] = uint8_t(row[pr.offset]) / 255.0f;
      }
    }
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      fail(path, "vertex " + std::to_string(i) + " has a non-finite coordinate");
    ds.points.push_back(p);
    ds.pointColors.push_back(c);
  }
}

}  // namespace splatrel
