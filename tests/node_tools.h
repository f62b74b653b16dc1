#pragma once
// The Node.js tools tests/browser/package-lock.json pins (`npm ci` there; tools/setup_and_test.sh runs it).
#include <catch2/catch.hpp>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace splatrel::test {

// splat-transform (PlayCanvas): converts splats between .ply, .compressed.ply, .sog, .spz, .splat and .csv. Empty
// when it or node is missing: a WARN says so, and under SPLATREL_REQUIRE_BROWSER (the suite's command) it fails.
inline std::string splatTransform() {
  const std::filesystem::path bin = std::filesystem::path(SPLATREL_SOURCE_DIR) / "tests/browser/node_modules/.bin/splat-transform";
  if (std::filesystem::exists(bin) && std::system("node --version > /dev/null 2>&1") == 0) return bin.string();
  if (std::getenv("SPLATREL_REQUIRE_BROWSER"))
    FAIL("SPLATREL_REQUIRE_BROWSER is set but node or tests/browser/node_modules/.bin/splat-transform is missing");
  WARN("skipped: needs node and `npm ci` in tests/browser (tools/setup_and_test.sh runs it)");
  return "";
}

// Runs splat-transform IN OUT (overwriting, on the CPU); its output goes to OUT.log. True on success.
inline bool convertSplat(const std::string& tool, const std::filesystem::path& in, const std::filesystem::path& out) {
  const std::string cmd = "'" + tool + "' -w -g cpu -i 1 '" + in.string() + "' '" + out.string() + "' > '" + out.string() + ".log' 2>&1";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace splatrel::test
