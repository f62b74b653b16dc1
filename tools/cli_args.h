#pragma once
// A small strict argument parser: every flag must be declared; unknown flags and missing values are errors.
// parseCommandLine reads a command's flags by its option table (engine/options/option_table.h).
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/options/option_table.h"

namespace splatrel::cli {

// A command line the command cannot take (unknown flag, missing or malformed value, wrong arguments): exit 2.
// Any other error (a file, the data, the device) exits 1.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// --help / -h among a command's arguments: what its parser accepts, for `splatrel help CMD` to print.
struct HelpRequested {
  std::set<std::string> valueFlags, switches;
  std::string flagLines;  // the option table's usage lines (flag, help, default)
};

class Args {
 public:
  // valueFlags take a value ("--steps 100" or "--steps=100"); switches take none.
  Args(int argc, char** argv, int first, const std::set<std::string>& valueFlags, const std::set<std::string>& switches,
       const std::string& flagLines = "") {
    for (int i = first; i < argc; ++i) {
      std::string a = argv[i];
      if ((a == "--help" || a == "-h") && !valueFlags.count(a) && !switches.count(a)) throw HelpRequested{valueFlags, switches, flagLines};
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

// A command's flags for `splatrel help CMD` and docs/cli.md, whatever its options struct.
struct CommandFlags {
  std::string text;      // options::usage
  std::string markdown;  // options::markdown
};
template <class T>
CommandFlags commandFlags(const options::Table<T>& table) {
  return {options::usage(table, T{}), options::markdown(table, T{})};
}

// `--device D`, as every command that runs on the device takes it.
template <class T>
options::Option<T> deviceOption(std::string T::*field) {
  return options::text("--device", "device", field, "D",
                       "Vulkan device: index or name substring (empty: SPLATREL_DEVICE, else the first GPU, else lavapipe)");
}

// `--relevancy` and `--text-encoder`, as query, eval and the graph commands take them (relevancyModeOf reads the
// first's value).
template <class T>
options::Option<T> relevancyOption(std::string T::*field) {
  return options::choice(
      "--relevancy", "relevancy", field, {"vocabulary", "canonical"},
      "vocabulary: a predicate against the other trained sets and the negatives; canonical: the paper's, against the negatives");
}
template <class T>
options::Option<T> textEncoderOption(std::string T::*field) {
  return options::text("--text-encoder", "text_encoder", field, "SPEC", "the query text encoder (default: the field's)");
}

// Stores the flags of `table` that `a` holds into `opt`, in the table's order (a repeatable flag's values in the
// order given); a value the table refuses is a usage error naming the flag. `given` gets their config keys.
template <class T>
void applyFlags(const options::Table<T>& table, const Args& a, T& opt, std::set<std::string>* given = nullptr) {
  for (const auto& o : table) {
    if (!a.has(o.flag)) continue;
    if (given) given->insert(o.key);
    try {
      if (o.isSwitch()) o.set(opt, "");
      else if (o.repeatable)
        for (const auto& v : a.all(o.flag)) o.set(opt, v);
      else o.set(opt, a.str(o.flag));
    } catch (const std::runtime_error& e) {
      throw UsageError(e.what());
    }
  }
}

// The flags of tables, as Args takes them.
template <class T>
void declareFlags(const options::Table<T>& table, std::set<std::string>& values, std::set<std::string>& switches) {
  for (const auto& o : table) (o.isSwitch() ? switches : values).insert(o.flag);
}

// The command line of a command by its option table: every flag the table lists (applyFlags), anything else a
// usage error; --help throws HelpRequested with the table's lines. The positional arguments are the returned
// Args' positional().
template <class T>
Args parseCommandLine(int argc, char** argv, const options::Table<T>& table, T& opt, std::set<std::string>* given = nullptr) {
  std::set<std::string> values, switches;
  declareFlags(table, values, switches);
  Args a(argc, argv, 2, values, switches, options::usage(table, T{}));
  applyFlags(table, a, opt, given);
  return a;
}

}  // namespace splatrel::cli
