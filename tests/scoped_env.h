#pragma once
// Sets environment variables for the lifetime of a scope (test switches the rasterizer reads when it is built).
#include <cstdlib>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

namespace splatrel::test {

class ScopedEnv {
 public:
  // Sets each (name, value) until the end of the scope.
  ScopedEnv(std::initializer_list<std::pair<const char*, const char*>> vars) {
    for (auto& [k, v] : vars) {
      setenv(k, v, 1);
      vars_.emplace_back(k);
    }
  }
  ~ScopedEnv() {
    for (auto& k : vars_) unsetenv(k.c_str());
  }
  ScopedEnv(const ScopedEnv&) = delete;
  ScopedEnv& operator=(const ScopedEnv&) = delete;

 private:
  std::vector<std::string> vars_;
};

}  // namespace splatrel::test
