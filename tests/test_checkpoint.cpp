// RUN/checkpoint.bin alone (engine/io/checkpoint.h): what is written reads back bit for bit, and a damaged file is
// refused naming the file and the field before anything it claims is allocated. The resume tests (test_fit,
// test_fields) cover the trainer around it.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "engine/io/checkpoint.h"
#include "engine/io/image_io.h"
#include "tests/temp_dir.h"

using namespace splatrel;
namespace fs = std::filesystem;

namespace {
GaussianModel model(size_t n, uint32_t channels) {
  GaussianModel m;
  m.featureChannels = channels;
  m.resize(n);
  for (int g = 0; g < kParamGroups; ++g)
    for (size_t k = 0; k < m.data[size_t(g)].size(); ++k) m.data[size_t(g)][k] = std::sin(float(g * 100 + int(k)));
  return m;
}
std::string refusal(const std::string& path) {
  try {
    readCheckpoint(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("checkpoint: written and read back bit for bit, with and without moments and objective state", "[checkpoint]") {
  const fs::path dir = test::freshTempDir("checkpoint_roundtrip");
  const GaussianModel m = model(5, 3);
  AdamMoments mom;
  for (int g = 0; g < kParamGroups; ++g) {
    mom[size_t(g)][0] = m.data[size_t(g)];
    mom[size_t(g)][1].assign(m.data[size_t(g)].size(), 0.25f);
  }
  const std::vector<float> accum{0.5f, 0, 1, 2, 3};
  const std::vector<uint32_t> seen{1, 0, 7, 70000, 2};
  for (const std::string& objective : {std::string("decoder bytes\0x", 15), std::string()}) {
    const std::string p = (dir / "checkpoint.bin").string();
    writeCheckpoint(p, 123, m, objective.empty() ? AdamMoments{} : mom, accum, seen,
                    CheckpointSections{objective, objective.empty() ? "" : "affine",
                                       objective.empty() ? std::vector<float>{} : std::vector<float>{0.1f, 0, 0.2f, 0.3f, 0.4f},
                                       objective.empty() ? "" : std::string(44, '\x01')});
    const Checkpoint c = readCheckpoint(p);
    CHECK(c.step == 123);
    CHECK(c.model.count == 5);
    CHECK(c.model.featureChannels == 3);
    for (int g = 0; g < kParamGroups; ++g) {
      CHECK(c.model.data[size_t(g)] == m.data[size_t(g)]);
      CHECK(c.moments[size_t(g)][0] == (objective.empty() ? std::vector<float>{} : mom[size_t(g)][0]));
    }
    CHECK(c.gradAccum == accum);
    CHECK(c.visibleCount == seen);
    CHECK(c.sections.objective == objective);
    CHECK(c.sections.appearance == (objective.empty() ? "" : "affine"));
    CHECK(c.sections.filter3d.size() == (objective.empty() ? 0u : 5u));
    CHECK(c.sections.background == (objective.empty() ? "" : std::string(44, '\x01')));
  }
  // A learned background section of another length is refused.
  const std::string p = (dir / "checkpoint.bin").string();
  writeCheckpoint(p, 1, m, AdamMoments{}, accum, seen, CheckpointSections{"", "", {}, std::string(40, '\0')});
  CHECK_THROWS_WITH(readCheckpoint(p),
                    Catch::Contains("checkpoint.bin") && Catch::Contains("the learned background holds 40 bytes, not 44"));
  fs::remove_all(dir);
}

TEST_CASE("checkpoint: truncated, oversized, inconsistent or non-finite files are refused naming the file and the field", "[checkpoint]") {
  const fs::path dir = test::freshTempDir("checkpoint_bad");
  const std::string p = (dir / "checkpoint.bin").string();
  const GaussianModel m = model(4, 2);
  writeCheckpoint(p, 10, m, AdamMoments{}, {0, 0, 0, 0}, {0, 0, 0, 0});
  const std::string good = readFileBytes(p);
  // Every truncation is refused and names the file.
  for (size_t n = 0; n < good.size(); n += 3) {
    std::ofstream(p, std::ios::binary | std::ios::trunc).write(good.data(), std::streamsize(n));
    INFO("truncated to " << n);
    CHECK(refusal(p).find(p) == 0);
  }
  auto patched = [&](size_t at, const void* v, size_t n) {
    std::string b = good;
    std::memcpy(&b[at], v, n);
    std::ofstream(p, std::ios::binary | std::ios::trunc) << b;
    return refusal(p);
  };
  const uint64_t huge = uint64_t(1) << 40;
  CHECK(patched(12, &huge, 8).find("does not fit in the file") != std::string::npos);  // the Gaussian count
  const uint64_t five = 5;  // the means vector claims 5 values for 4 Gaussians (3 each)
  CHECK(patched(24, &five, 8).find("parameter 'means' holds 5 values") != std::string::npos);
  const float nan = std::nanf("");
  CHECK(patched(32, &nan, 4).find("parameter 'means' value 0 is not finite") != std::string::npos);
  const uint32_t channels = 100000;
  CHECK(patched(20, &channels, 4).find("feature channels") != std::string::npos);
  // The view counts are floats on disk; one that is not a count is refused (a float-to-unsigned cast of -1 is UB).
  const float minusOne = -1.0f;
  CHECK(patched(good.size() - 8 - 4, &minusOne, 4).find("view count 3 is not a count") != std::string::npos);
  std::ofstream(p, std::ios::binary | std::ios::trunc) << good << "XXXX" << std::string(8, '\0');  // a section nobody writes
  CHECK(refusal(p).find("unknown or repeated section") != std::string::npos);
  fs::remove_all(dir);
}
