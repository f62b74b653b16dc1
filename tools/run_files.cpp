#include "tools/run_files.h"

#include <filesystem>
#include <fstream>

#include "engine/io/json_file.h"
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
  if (!fs::exists(p)) throw std::runtime_error(p + ": not found (is " + run + " a splatrel fit output folder?)");
  return readJsonFile(p);
}

DatasetOptions runDatasetOptions(const FitCommandOptions& fitted, const json& config, const std::string& configPath) {
  DatasetOptions d = fitted.dataset;
  d.background = fitted.fit.background;
  if (fitted.fit.learnBackground && config.contains("learned_background")) {
    const json& lb = config["learned_background"];
    if (!lb.is_array() || lb.size() != 3)
      throw std::runtime_error(configPath + ": \"learned_background\" must be an array of three numbers");
    for (size_t k = 0; k < 3; ++k) {
      if (!lb[k].is_number() || !(lb[k].get<double>() >= 0 && lb[k].get<double>() <= 1))
        throw std::runtime_error(configPath + ": \"learned_background\" components must be numbers in [0, 1]");
      d.background[int(k)] = lb[k].get<float>();
    }
  }
  return d;
}

DatasetOptions runDatasetOptions(const json& config, const std::string& run) {
  const std::string cfgPath = (fs::path(run) / "config.json").string();
  FitCommandOptions o;
  options::fromJson(fitCommandTable(), config, o, cfgPath);
  return runDatasetOptions(o, config, cfgPath);
}

RunFiles loadRun(const std::string& run) {
  RunFiles r;
  r.config = readRunConfig(run);
  const std::string cfgPath = (fs::path(run) / "config.json").string();
  options::fromJson(fitCommandTable(), r.config, r.options, cfgPath);
  r.dataset = runDatasetOptions(r.options, r.config, cfgPath);
  if (!r.config.contains("data") || !r.config["data"].is_string()) throw std::runtime_error(cfgPath + ": \"data\" missing or not a string");
  r.dataDir = r.config["data"].get<std::string>();
  std::string ply = (fs::path(run) / "point_cloud.ply").string();
  if (!fs::exists(ply)) throw std::runtime_error(ply + ": not found (has the fit finished?)");
  r.model = readGaussianPly(ply, &r.shDegree);
  return r;
}

FieldDecoders loadRunFields(const RunFiles& rf, const std::string& run) {
  FieldDecoders dec = FieldDecoders::load((fs::path(run) / "fields.bin").string());
  if (rf.model.featureChannels != dec.channels)
    throw std::runtime_error(run + ": point_cloud.ply has " + std::to_string(rf.model.featureChannels) + " feature channels, fields.bin " +
                             std::to_string(dec.channels));
  return dec;
}

}  // namespace splatrel
