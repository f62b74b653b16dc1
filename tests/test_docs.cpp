// The documentation as a newcomer reads it: no path of the machine it was written on (a temporary folder, a home or
// work directory), so every command and script it cites is one in the repository.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

TEST_CASE("docs and README name no machine paths", "[docs]") {
  const fs::path root = SPLATREL_SOURCE_DIR;
  std::vector<fs::path> files = {root / "README.md"};
  for (const auto& e : fs::directory_iterator(root / "docs"))
    if (e.path().extension() == ".md") files.push_back(e.path());
  REQUIRE(files.size() >= 5);
  const std::regex machinePath(R"((^|[\s`'"(=])(/tmp|/work|/root|/home|/Users|/mnt)/[^\s`'")]*)");
  for (const auto& f : files) {
    std::ifstream in(f);
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      std::smatch m;
      if (std::regex_search(line, m, machinePath)) FAIL_CHECK(f.filename().string() << ":" << n << " names a machine path: " << m.str(0));
    }
  }
}

TEST_CASE("the pictures in docs carry no machine path in their metadata (a PNG's Software or history text)", "[docs]") {
  const fs::path root = SPLATREL_SOURCE_DIR;
  size_t pictures = 0;
  for (const auto& e : fs::directory_iterator(root / "docs" / "images")) {
    std::ifstream in(e.path(), std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    ++pictures;
    for (const char* p : {"/tmp/", "/work/", "/root/", "/home/", "/Users/"})
      if (bytes.find(p) != std::string::npos) FAIL_CHECK(e.path().filename().string() << " holds the machine path " << p << "...");
  }
  CHECK(pictures >= 5);
}

TEST_CASE("test names hold no semicolon (CTest splits a discovered name on it and runs no test)", "[docs]") {
  const std::regex named(R"re(TEST_CASE\("([^"]*)")re");
  size_t cases = 0;
  for (const auto& e : fs::directory_iterator(fs::path(SPLATREL_SOURCE_DIR) / "tests")) {
    if (e.path().extension() != ".cpp") continue;
    std::ifstream in(e.path());
    std::stringstream text;
    text << in.rdbuf();
    const std::string s = text.str();
    for (std::sregex_iterator it(s.begin(), s.end(), named), end; it != end; ++it, ++cases)
      if ((*it)[1].str().find(';') != std::string::npos) FAIL_CHECK(e.path().filename().string() << ": \"" << (*it)[1].str() << "\"");
  }
  CHECK(cases > 100);
}

TEST_CASE("every header opens with a line saying what it holds", "[docs]") {
  const fs::path root = SPLATREL_SOURCE_DIR;
  size_t headers = 0;
  for (const char* dir : {"engine", "fields", "tools", "tests"})
    for (const auto& e : fs::recursive_directory_iterator(root / dir)) {
      if (e.path().extension() != ".h" || e.path().string().find("node_modules") != std::string::npos) continue;
      std::ifstream in(e.path());
      std::string first, second;
      std::getline(in, first);
      std::getline(in, second);
      ++headers;
      INFO(fs::relative(e.path(), root).string());
      // The layouts GLSL includes too keep include guards below their opening comment.
      if (first.rfind("// ", 0) == 0 && e.path().filename().string().find("_layout.h") != std::string::npos) continue;
      CHECK(first == "#pragma once");
      CHECK(second.rfind("// ", 0) == 0);
    }
  CHECK(headers >= 100);
}
