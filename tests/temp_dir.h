#pragma once
// A fresh, empty folder under the system temp dir for one test: splatrel_NAME_PID (removed first if it exists).
#include <unistd.h>

#include <filesystem>
#include <string>

namespace splatrel::test {
inline std::filesystem::path freshTempDir(const std::string& name) {
  std::filesystem::path p = std::filesystem::temp_directory_path() / ("splatrel_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p;
}
}  // namespace splatrel::test
