#include "fields/scene/scene_truth.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <stdexcept>

#include "engine/io/json_file.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<SceneObjectEntry> readSceneObjects(const std::string& dataDir) {
  const std::string path = (fs::path(dataDir) / "objects.json").string();
  std::vector<SceneObjectEntry> out;
  if (!fs::exists(path)) return out;
  const json j = readJsonFile(path);
  try {
    for (const auto& o : j.at("objects"))
      out.push_back({o.at("id").get<int>(), o.value("name", std::string()), o.at("class").get<std::string>()});
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": objects: " + e.what());
  }
  return out;
}

bool hasSceneRelationships(const std::string& dataDir) { return fs::exists(fs::path(dataDir) / "relationships.json"); }

SceneRelationships readSceneRelationships(const std::string& dataDir) {
  const std::string path = (fs::path(dataDir) / "relationships.json").string();
  const json j = readJsonFile(path);
  SceneRelationships r;
  try {
    const json& scan = j.at("scans").at(0);
    for (const auto& [id, c] : scan.at("objects").items()) r.classOf[std::stoi(id)] = c.get<std::string>();
    for (const auto& t : scan.at("relationships"))
      r.triples.push_back({t.at(0).get<int>(), t.at(1).get<int>(), t.at(3).get<std::string>()});
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": scans[0]: " + e.what());
  }
  try {
    if (j.contains("predicates"))
      for (const auto& p : j.at("predicates")) r.predicates.push_back(p.get<std::string>());
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": predicates: " + e.what());
  }
  return r;
}

SceneMaps readSceneMaps(const std::string& dataDir) {
  const std::string path = (fs::path(dataDir) / "transforms.json").string();
  const json t = readJsonFile(path);
  SceneMaps m;
  try {
    m.depthUnit = t.value("depth_unit_scale_factor", 0.001);
    for (const auto& fr : t.at("frames")) {
      if (!fr.contains("instance_file_path") || !fr.contains("file_path")) continue;
      SceneFrameMaps f;
      f.instance = (fs::path(dataDir) / fr["instance_file_path"].get<std::string>()).string();
      if (fr.contains("depth_file_path")) f.depth = (fs::path(dataDir) / fr["depth_file_path"].get<std::string>()).string();
      m.frames[fs::path(fr["file_path"].get<std::string>()).stem().string()] = f;
    }
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": frames: " + e.what());
  }
  return m;
}

}  // namespace splatrel
