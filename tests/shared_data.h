#pragma once
// Access to the third-party data in ../shared/data: tests that need it skip with a message when it is absent.
#include <filesystem>
#include <string>

#include <catch2/catch.hpp>

namespace splatrel::test {
inline std::string sharedData(const std::string& name) {
  namespace fs = std::filesystem;
  for (fs::path base : {fs::path(SPLATREL_SOURCE_DIR) / ".." / "shared" / "data", fs::path("../shared/data")})
    if (fs::exists(base / name)) return (base / name).string();
  return "";
}
}  // namespace splatrel::test

// Skips the current test case (with a message) when ../shared/data/NAME is absent.
#define REQUIRE_SHARED_DATA(var, name)                                                            \
  const std::string var = splatrel::test::sharedData(name);                                       \
  if (var.empty()) {                                                                              \
    WARN("skipped: ../shared/data/" name " is absent (third-party data, not in the repository)"); \
    return;                                                                                       \
  }
