// Blender / NeRF-synthetic datasets: transforms_train.json, transforms_test.json or transforms_val.json.
#include <filesystem>

#include "engine/io/dataset.h"
#include "engine/io/dataset_readers.h"

namespace splatrel::datasets {

namespace fs = std::filesystem;

void loadBlender(const fs::path& p, const DatasetOptions& opt, Dataset& ds) {
  ds.train = loadTransforms((p / "transforms_train.json").string(), opt, true);
  for (const char* split : {"transforms_test.json", "transforms_val.json"})
    if (fs::exists(p / split)) {
      ds.test = loadTransforms((p / split).string(), opt, opt.loadTestImages);
      break;
    }
}

}  // namespace splatrel::datasets
