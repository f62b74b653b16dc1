#pragma once
// What a fit leaves in RUN/ and how the other commands read it back: the options table of `fit` (the fit's, the
// dataset reader's, the fields'), RUN/config.json, RUN/point_cloud.ply.
#include <nlohmann/json.hpp>

#include <string>

#include "engine/io/dataset.h"
#include "engine/options/option_table.h"
#include "engine/raster/gaussian_model.h"
#include "engine/train/fit_options.h"
#include "fields/field_decoders.h"
#include "fields/field_options.h"

namespace splatrel {

struct FitCommandOptions {
  FitOptions fit;
  DatasetOptions dataset;
  FieldOptions fields;
};
const options::Table<FitCommandOptions>& fitCommandTable();

// RUN/config.json, parsed (errors name the file).
nlohmann::json readRunConfig(const std::string& run);

// The dataset options a run was fitted with; their background is the one the run renders over: --background, or
// the color the fit learned (config.json's "learned_background", written at the end of a --learn-background fit).
DatasetOptions runDatasetOptions(const FitCommandOptions& fitted, const nlohmann::json& config, const std::string& configPath);
// The same from RUN/config.json alone.
DatasetOptions runDatasetOptions(const nlohmann::json& config, const std::string& run);

struct RunFiles {
  nlohmann::json config;
  FitCommandOptions options;  // as the run was fitted (keys its config lacks keep their defaults)
  DatasetOptions dataset;     // with the run's background
  std::string dataDir;
  GaussianModel model;
  int shDegree = 0;
};
// Reads RUN/config.json and RUN/point_cloud.ply; throws naming the file when either is missing or broken.
RunFiles loadRun(const std::string& run);
// RUN/fields.bin, its channel count checked against the run's PLY; throws naming the file (a run fitted without
// --fields has none).
FieldDecoders loadRunFields(const RunFiles& rf, const std::string& run);

}  // namespace splatrel
