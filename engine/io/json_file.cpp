#include "engine/io/json_file.h"

#include <fstream>
#include <stdexcept>

namespace splatrel {

nlohmann::json readJsonFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": not found");
  try {
    return nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(path + ": malformed JSON (" + e.what() + ")");
  }
}

}  // namespace splatrel
