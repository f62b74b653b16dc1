#include "fields/supervision/supervision_layout.h"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "engine/io/json_file.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

std::string somDir(const std::string& dataDir) { return (fs::path(dataDir) / "som").string(); }
std::string somImagePath(const std::string& dataDir, const std::string& stem) {
  return (fs::path(somDir(dataDir)) / (stem + ".png")).string();
}

std::string relationStorePath(const std::string& dataDir, const std::string& given) {
  return given.empty() ? (fs::path(dataDir) / "relations" / "store.bin").string() : given;
}

std::vector<SupervisionFrame> supervisionFrames(const std::string& dataDir, const std::string& answersDir) {
  fs::path root(dataDir);
  fs::path tj = root / "transforms.json";
  if (!fs::exists(tj)) tj = root / "transforms_train.json";
  if (!fs::exists(tj)) throw std::runtime_error(dataDir + ": no transforms.json or transforms_train.json");
  const json j = readJsonFile(tj.string());
  if (!j.contains("frames") || !j["frames"].is_array()) throw std::runtime_error(tj.string() + ": field 'frames' missing or not a list");
  auto firstExisting = [](std::initializer_list<fs::path> c) {
    for (const auto& p : c)
      if (fs::exists(p)) return p.string();
    return std::string();
  };
  std::vector<SupervisionFrame> out;
  for (size_t i = 0; i < j["frames"].size(); ++i) {
    const json& fr = j["frames"][i];
    if (!fr.contains("file_path") || !fr["file_path"].is_string())
      throw std::runtime_error(tj.string() + ": frames[" + std::to_string(i) + "].file_path missing or not a string");
    fs::path img = root / fr["file_path"].get<std::string>();
    if (!img.has_extension() && !fs::exists(img)) img += ".png";  // Blender writes "./train/r_0"
    SupervisionFrame s;
    s.stem = img.stem().string();
    s.imagePath = img.lexically_normal().string();
    if (fr.contains("mask_file_path") && fr["mask_file_path"].is_string())
      s.maskPath = (root / fr["mask_file_path"].get<std::string>()).lexically_normal().string();
    else s.maskPath = firstExisting({root / "masks" / (s.stem + ".png"), root / "masks" / (s.stem + ".json")});
    if (!answersDir.empty())
      s.answerPath = firstExisting({fs::path(answersDir) / (s.stem + ".json"), fs::path(answersDir) / (s.stem + ".txt")});
    else if (fr.contains("answer_file_path") && fr["answer_file_path"].is_string() &&
             fs::exists(root / fr["answer_file_path"].get<std::string>()))
      s.answerPath = (root / fr["answer_file_path"].get<std::string>()).lexically_normal().string();
    else s.answerPath = firstExisting({root / "answers" / (s.stem + ".json"), root / "answers" / (s.stem + ".txt")});
    out.push_back(s);
  }
  return out;
}

}  // namespace splatrel
