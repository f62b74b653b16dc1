#pragma once
// One reader for the JSON files splatrel reads back (config.json, objects.json, relationships.json, transforms.json,
// query files): the whole file parsed, errors naming the file (and the byte where the parse stopped).
#include <nlohmann/json.hpp>

#include <string>

namespace splatrel {

// Throws "PATH: not found" or "PATH: malformed JSON (...)".
nlohmann::json readJsonFile(const std::string& path);

}  // namespace splatrel
