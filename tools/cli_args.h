#pragma once
// A small strict argument parser: every flag must be declared; unknown flags and missing values are errors.
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace splatrel::cli {

// A command line the command cannot take (unknown flag, missing or malformed value, wrong arguments): exit 2.
// Any other error (a file, the data, the device) exits 1.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// --help / -h among a command's arguments: what its parser accepts, for `splatrel help CMD` to print.
struct HelpRequested {
  std::set<std::string> valueFlags, switches;
};

class Args {
 public:
  // valueFlags take a value ("--steps 100" or "--steps=100"); switches take none.
  Args(int argc, char** argv, int first, const std::set<std::string>& valueFlags, const std::set<std::string>& switches) {
    for (int i = first; i < argc; ++i) {
      std::string a = argv[i];
      if ((a == "--help" || a == "-h") && !valueFlags.count(a) && !switches.count(a)) throw HelpRequested{valueFlags, switches};
      if (a.rfind("--", 0) == 0 || (a.size() == 2 && a[0] == '-' && !std::isdigit(a[1]))) {
        std::string key = a, val;
        bool hasEq = false;
        if (auto eq = a.find('='); eq != std::string::npos) {
          key = a.substr(0, eq);
          val = a.substr(eq + 1);
          hasEq = true;
        }
        if (valueFlags.count(key)) {
          if (!hasEq) {
            if (i + 1 >= argc) throw UsageError("flag " + key + " needs a value");
            val = argv[++i];
          }
          values_[key] = val;
          all_[key].push_back(val);
        } else if (switches.count(key)) {
          if (hasEq) throw UsageError("flag " + key + " takes no value");
          switches_.insert(key);
        } else {
          throw UsageError("unknown flag '" + key + "'");
        }
      } else {
        positional_.push_back(a);
      }
    }
  }
  bool has(const std::string& k) const { return values_.count(k) || switches_.count(k); }
  std::string str(const std::string& k, const std::string& def = "") const {
    auto it = values_.find(k);
    return it == values_.end() ? def : it->second;
  }
  long integer(const std::string& k, long def) const {
    auto it = values_.find(k);
    if (it == values_.end()) return def;
    size_t pos = 0;
    long v = 0;
    try {
      v = std::stol(it->second, &pos);
    } catch (...) {
      pos = 0;
    }
    if (it->second.empty() || pos != it->second.size()) throw UsageError("flag " + k + " expects an integer, got '" + it->second + "'");
    return v;
  }
  double real(const std::string& k, double def) const {
    auto it = values_.find(k);
    if (it == values_.end()) return def;
    size_t pos = 0;
    double v = 0;
    try {
      v = std::stod(it->second, &pos);
    } catch (...) {
      pos = 0;
    }
    if (pos != it->second.size()) throw UsageError("flag " + k + " expects a number, got '" + it->second + "'");
    return v;
  }
  // Every value of a repeatable flag, in the order given.
  std::vector<std::string> all(const std::string& k) const {
    auto it = all_.find(k);
    return it == all_.end() ? std::vector<std::string>{} : it->second;
  }
  const std::vector<std::string>& positional() const { return positional_; }

 private:
  std::map<std::string, std::string> values_;
  std::map<std::string, std::vector<std::string>> all_;
  std::set<std::string> switches_;
  std::vector<std::string> positional_;
};

}  // namespace splatrel::cli
