#include "tools/run_files.h"

#include <filesystem>
#include <fstream>

#include "engine/io/ply_io.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

const options::Table<FitCommandOptions>& fitCommandTable() {
  static const auto table = options::concat(options::concat(options::lift(fitOptionTable(), &FitCommandOptions::fit),
                                                            options::lift(datasetOptionTable(), &FitCommandOptions::dataset)),
                                            options::lift(fieldOptionTable(), &FitCommandOptions::fields));
  return table;
}

json readRunConfig(const std::string& run) {
  std::string p = (fs::path(run) / "config.json").string();
  std::ifstream f(p);
  if (!f) throw std::runtime_error(p + ": not found (is " + run + " a splatrel fit output folder?)");
  try {
    return json::parse(f);
  } catch (const std::exception& e) {
    throw std::runtime_error(p + ": malformed JSON: " + e.what());
  }
}

RunFiles loadRun(const std::string& run) {
  RunFiles r;
  r.config = readRunConfig(run);
  const std::string cfgPath = (fs::path(run) / "config.json").string();
  options::fromJson(fitCommandTable(), r.config, r.options, cfgPath);
  r.dataset = r.options.dataset;
  r.dataset.background = r.options.fit.background;
  if (!r.config.contains("data") || !r.config["data"].is_string()) throw std::runtime_error(cfgPath + ": \"data\" missing or not a string");
  r.dataDir = r.config["data"].get<std::string>();
  std::string ply = (fs::path(run) / "point_cloud.ply").string();
  if (!fs::exists(ply)) throw std::runtime_error(ply + ": not found (has the fit finished?)");
  r.model = readGaussianPly(ply, &r.shDegree);
  return r;
}

}  // namespace splatrel
