#include "engine/io/checkpoint.h"

#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "engine/io/byte_io.h"
#include "engine/io/image_io.h"

namespace splatrel {

namespace {
constexpr char kMagic[8] = {'S', 'P', 'L', 'C', 'K', 'P', 'T', '1'};
constexpr uint32_t kMaxFeatureChannels = 4096;
constexpr uint32_t kAppearanceTag = 0x52505041u;  // "APPR"
constexpr uint32_t kFilter3dTag = 0x33544c46u;    // "FLT3"
constexpr uint32_t kBackgroundTag = 0x44474b42u;  // "BKGD"
}  // namespace

void writeCheckpoint(const std::string& path, int step, const GaussianModel& model, const AdamMoments& moments,
                     const std::vector<float>& gradAccum, const std::vector<uint32_t>& visibleCount, const CheckpointSections& sections) {
  std::string out(kMagic, 8);
  auto put = [&](const void* p, size_t n) { out.append(static_cast<const char*>(p), n); };
  auto putVec = [&](const std::vector<float>& v) {
    const uint64_t n = v.size();
    put(&n, 8);
    put(v.data(), n * 4);
  };
  const int32_t st = step;
  const uint64_t count = model.count;
  const uint32_t C = model.featureChannels;
  put(&st, 4);
  put(&count, 8);
  put(&C, 4);
  for (int g = 0; g < kParamGroups; ++g) putVec(model.data[size_t(g)]);
  for (int g = 0; g < kParamGroups; ++g)
    for (int k = 0; k < 2; ++k) putVec(moments[size_t(g)][size_t(k)]);
  putVec(gradAccum);
  putVec(std::vector<float>(visibleCount.begin(), visibleCount.end()));
  const uint64_t on = sections.objective.size();  // length-prefixed, 0 without an objective
  put(&on, 8);
  out += sections.objective;
  // Then optional sections to the end of the file: uint32 tag, uint64 length, bytes.
  auto section = [&](uint32_t tag, const void* p, uint64_t n) {
    if (!n) return;
    put(&tag, 4);
    put(&n, 8);
    put(p, n);
  };
  section(kAppearanceTag, sections.appearance.data(), sections.appearance.size());
  section(kFilter3dTag, sections.filter3d.data(), sections.filter3d.size() * 4);
  section(kBackgroundTag, sections.background.data(), sections.background.size());
  writeFileAtomic(path, out);
}

Checkpoint readCheckpoint(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw std::runtime_error(path + ": not a file");
  const std::string bytes = readFileBytes(path);
  const uint64_t size = bytes.size();
  ByteReader in(bytes, path);
  auto fail = [&](const std::string& why) { in.fail(why); };
  auto get = [&](void* p, uint64_t n, const char* what) { in.read(p, size_t(n), what); };
  // A float vector that must hold `expected` values (or, where `mayBeEmpty`, none).
  auto getVec = [&](std::vector<float>& v, uint64_t expected, bool mayBeEmpty, const std::string& what) {
    const uint64_t n = in.scalar<uint64_t>(what);
    if (n != expected && !(mayBeEmpty && n == 0))
      fail(what + " holds " + std::to_string(n) + " values, the header's Gaussian count needs " + std::to_string(expected));
    v = in.array<float>(n, what);
    for (size_t k = 0; k < v.size(); ++k)
      if (!std::isfinite(v[k])) fail(what + " value " + std::to_string(k) + " is not finite");
  };
  in.expect(kMagic, 8, "not a splatrel checkpoint");
  Checkpoint c;
  int32_t st;
  uint64_t count;
  uint32_t C;
  get(&st, 4, "the step");
  get(&count, 8, "the Gaussian count");
  get(&C, 4, "the feature channels");
  if (st < 0) fail("negative step " + std::to_string(st));
  if (C > kMaxFeatureChannels) fail(std::to_string(C) + " feature channels (at most " + std::to_string(kMaxFeatureChannels) + ")");
  // Every Gaussian takes at least 3 + 3 + 4 + 1 + 3 floats in the parameters alone.
  if (count > size / (14 * 4))
    fail("a count of " + std::to_string(count) + " Gaussians does not fit in the file's " + std::to_string(size) + " bytes");
  c.step = st;
  c.model.featureChannels = C;
  c.model.count = size_t(count);
  for (int g = 0; g < kParamGroups; ++g)
    getVec(c.model.data[size_t(g)], count * c.model.width(ParamGroup(g)), false,
           std::string("parameter '") + paramGroupName(ParamGroup(g)) + "'");
  for (int g = 0; g < kParamGroups; ++g)
    for (int k = 0; k < 2; ++k)
      getVec(c.moments[size_t(g)][size_t(k)], c.model.data[size_t(g)].size(), true,
             std::string(k ? "second" : "first") + " Adam moment of '" + paramGroupName(ParamGroup(g)) + "'");
  getVec(c.gradAccum, count, false, "the densification gradient sums");
  std::vector<float> vc;
  getVec(vc, count, false, "the densification view counts");
  c.visibleCount.resize(vc.size());
  for (size_t i = 0; i < vc.size(); ++i) {
    if (!(vc[i] >= 0 && vc[i] <= 4294967295.0f && vc[i] == std::floor(vc[i]))) fail("view count " + std::to_string(i) + " is not a count");
    c.visibleCount[i] = uint32_t(vc[i]);
  }
  if (!in.atEnd()) {  // checkpoints from before the feature fields end here
    uint64_t on;
    get(&on, 8, "the feature objective's length");
    if (on > in.remaining())
      fail("the feature objective's state claims " + std::to_string(on) + " bytes, " + std::to_string(in.remaining()) + " follow");
    c.sections.objective = in.bytes(on, "the feature objective's state");
  }
  while (!in.atEnd()) {
    uint32_t tag;
    uint64_t n;
    get(&tag, 4, "a section's tag");
    get(&n, 8, "a section's length");
    if (n > in.remaining()) fail("a section claims " + std::to_string(n) + " bytes, " + std::to_string(in.remaining()) + " follow");
    if (tag == kAppearanceTag && c.sections.appearance.empty()) {
      c.sections.appearance = in.bytes(n, "the appearance state");
    } else if (tag == kFilter3dTag && c.sections.filter3d.empty()) {
      if (n != count * 4) fail("the 3D filter holds " + std::to_string(n / 4) + " sizes for " + std::to_string(count) + " Gaussians");
      c.sections.filter3d.resize(size_t(count));
      get(c.sections.filter3d.data(), n, "the 3D filter");
      for (size_t i = 0; i < c.sections.filter3d.size(); ++i)
        if (!(c.sections.filter3d[i] >= 0 && std::isfinite(c.sections.filter3d[i])))
          fail("3D filter size " + std::to_string(i) + " is not a size");
    } else if (tag == kBackgroundTag && c.sections.background.empty()) {
      if (n != 44) fail("the learned background holds " + std::to_string(n) + " bytes, not 44");
      c.sections.background = in.bytes(n, "the learned background");
    } else {
      fail("unknown or repeated section " + std::to_string(tag));
    }
  }
  return c;
}

}  // namespace splatrel
