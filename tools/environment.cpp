#include "tools/environment.h"

#include <cstdlib>
#include <stdexcept>
#include <string>

namespace splatrel {

namespace {
const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}
uint64_t whole(const char* name, uint64_t lo, uint64_t hi, bool powerOfTwo) {
  const char* v = env(name);
  if (!v) return 0;
  char* end = nullptr;
  const unsigned long long x = std::strtoull(v, &end, 10);
  if (*end || x < lo || x > hi || (powerOfTwo && (x & (x - 1))))
    throw std::runtime_error(std::string(name) + "=" + v + ": expected a whole number in " + std::to_string(lo) + ".." +
                             std::to_string(hi) + (powerOfTwo ? ", a power of two" : ""));
  return x;
}
RasterKernels kernels(const char* name) {
  const char* v = env(name);
  if (!v) return RasterKernels::Auto;
  if (std::string(v) == "tile") return RasterKernels::Tile;
  if (std::string(v) == "subgroup") return RasterKernels::Subgroup;
  throw std::runtime_error(std::string(name) + "=" + v + ": expected tile or subgroup");
}
}  // namespace

RasterOptions rasterOptionsFromEnvironment() {
  RasterOptions o;
  o.forward = kernels("SPLATREL_FWD_LAYOUT");
  o.backward = kernels("SPLATREL_BWD_LAYOUT");
  if (const char* v = env("SPLATREL_TILE_SIZE")) {
    if (std::string(v) != "16" && std::string(v) != "8")
      throw std::runtime_error(std::string("SPLATREL_TILE_SIZE=") + v + ": expected 16 or 8");
    o.tileSize = uint32_t(std::atoi(v));
  }
  o.forwardRows = uint32_t(whole("SPLATREL_FWD_ROWS_PER_THREAD", 1, 16, true));
  o.backwardRows = uint32_t(whole("SPLATREL_BWD_ROWS_PER_THREAD", 1, 16, true));
  if (env("SPLATREL_SUBGROUP_COLS")) o.subgroupColumns = uint32_t(whole("SPLATREL_SUBGROUP_COLS", 1, 16, true));
  if (const char* v = env("SPLATREL_TILE_SORT")) {
    if (std::string(v) != "radix") throw std::runtime_error(std::string("SPLATREL_TILE_SORT=") + v + ": expected radix");
    o.radixTileSort = true;
  }
  o.radixThreads = uint32_t(whole("SPLATREL_RADIX_THREADS", 1, 256, true));
  o.slotLimit = size_t(whole("SPLATREL_SLOT_LIMIT", 1, ~uint64_t(0) >> 1, false));
  o.oneBlockBackward = env("SPLATREL_BWD_ONE_BLOCK") != nullptr;
  if (const char* v = env("SPLATREL_CULL_FIRST")) {
    if (std::string(v) != "on" && std::string(v) != "off")
      throw std::runtime_error(std::string("SPLATREL_CULL_FIRST=") + v + ": expected on or off");
    o.candidateCull = std::string(v) == "on" ? CandidateCull::On : CandidateCull::Off;
  }
  return o;
}

ContextOptions contextOptions(const std::string& device) {
  ContextOptions o;
  o.device = device.empty() && env("SPLATREL_DEVICE") ? std::string(env("SPLATREL_DEVICE")) : device;
  const char* v = env("SPLATREL_VALIDATION");
  o.validation = v && std::string(v) != "0";
  return o;
}

std::string apiKeyFromEnvironment(const std::string& variable) {
  const char* v = env(variable.c_str());
  return v ? v : "";
}

std::string textEncoderKeyFromEnvironment() {
  const std::string k = apiKeyFromEnvironment("SPLATREL_API_KEY");
  return k.empty() ? apiKeyFromEnvironment("OPENAI_API_KEY") : k;
}

}  // namespace splatrel
