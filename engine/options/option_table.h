#pragma once
// One table of {flag, config key, default, help} per options struct: the usage text, command-line parsing and the
// JSON config (both ways) all read it, so a default is written once, in the struct's member initializer.
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace splatrel::options {

template <class T>
struct Option {
  std::string flag;  // "--steps"
  std::string key;   // config key: "steps"
  std::string arg;   // placeholder in the usage text: "N"; empty for a switch
  std::string help;
  // Parses a command-line value (a switch gets ""), checks it and stores it; throws naming the flag.
  std::function<void(T&, const std::string&)> set;
  // The value as JSON (config files) and as text (the usage text's default).
  std::function<nlohmann::json(const T&)> get;
  // Checks a JSON value and stores it; throws naming the key.
  std::function<void(T&, const nlohmann::json&)> load;
  bool repeatable = false;  // given any number of times, each value kept (set appends)
  bool isSwitch() const { return arg.empty(); }
};

template <class T>
using Table = std::vector<Option<T>>;

namespace detail {
inline std::string show(const nlohmann::json& j) {
  if (j.is_string()) return j.get<std::string>();
  if (j.is_array()) {
    std::string s;
    for (size_t i = 0; i < j.size(); ++i) s += (i ? "," : "") + show(j[i]);
    return s;
  }
  if (j.is_number_float()) {
    std::ostringstream o;
    o << j.get<double>();
    return o.str();
  }
  return j.dump();
}
// The value as a double (exact for integers below 2^53), so that the range check sees it before any narrowing.
template <class V>
double parseNumber(const std::string& flag, const std::string& text) {
  size_t pos = 0;
  double v = 0;
  try {
    if constexpr (std::is_integral_v<V>) v = double(std::stoll(text, &pos));
    else v = std::stod(text, &pos);
  } catch (...) {
    pos = 0;
  }
  if (text.empty() || pos != text.size())
    throw std::runtime_error("flag " + flag + " expects " + (std::is_integral_v<V> ? "an integer" : "a number") + ", got '" + text + "'");
  return v;
}
}  // namespace detail

// An integer or real option in [lo, hi].
template <class T, class V>
Option<T> number(const std::string& flag, const std::string& key, V T::*field, double lo, double hi, const std::string& arg,
                 const std::string& help) {
  auto check = [=](const std::string& what, double v) {
    if (!(v >= lo && v <= hi)) {
      std::ostringstream o;
      o << std::setprecision(12) << what << " must be in [" << lo << ", " << hi << "], got " << v;
      throw std::runtime_error(o.str());
    }
  };
  Option<T> o{flag, key, arg, help, {}, {}, {}};
  o.set = [=](T& t, const std::string& s) {
    double v = detail::parseNumber<V>(flag, s);
    check("flag " + flag, v);
    t.*field = V(v);
  };
  o.get = [=](const T& t) { return nlohmann::json(t.*field); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_number()) throw std::runtime_error("\"" + key + "\" must be a number");
    if (std::is_integral_v<V> && !j.is_number_integer()) throw std::runtime_error("\"" + key + "\" must be an integer");
    double v = j.get<double>();
    check("\"" + key + "\"", v);
    t.*field = V(v);
  };
  return o;
}

// A string option with a fixed set of values (an empty list accepts any non-empty string).
template <class T>
Option<T> choice(const std::string& flag, const std::string& key, std::string T::*field, std::vector<std::string> values,
                 const std::string& help) {
  std::string arg;
  for (auto& v : values) arg += (arg.empty() ? "" : "|") + v;
  auto check = [=](const std::string& what, const std::string& v) {
    if (values.empty() ? !v.empty() : std::find(values.begin(), values.end(), v) != values.end()) return;
    throw std::runtime_error(what + " must be " + (values.empty() ? "a non-empty string" : "one of " + arg) + ", got '" + v + "'");
  };
  Option<T> o{flag, key, arg.empty() ? "TEXT" : arg, help, {}, {}, {}};
  o.set = [=](T& t, const std::string& s) {
    check("flag " + flag, s);
    t.*field = s;
  };
  o.get = [=](const T& t) { return nlohmann::json(t.*field); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_string()) throw std::runtime_error("\"" + key + "\" must be a string");
    check("\"" + key + "\"", j.get<std::string>());
    t.*field = j.get<std::string>();
  };
  return o;
}

// A free-text option (a path, a name); the empty string is allowed and usually means "the default".
template <class T>
Option<T> text(const std::string& flag, const std::string& key, std::string T::*field, const std::string& arg, const std::string& help) {
  Option<T> o{flag, key, arg, help, {}, {}, {}};
  o.set = [=](T& t, const std::string& s) { t.*field = s; };
  o.get = [=](const T& t) { return nlohmann::json(t.*field); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_string()) throw std::runtime_error("\"" + key + "\" must be a string");
    t.*field = j.get<std::string>();
  };
  return o;
}

// A switch (no value on the command line; a boolean in the config).
template <class T>
Option<T> flag(const std::string& flagName, const std::string& key, bool T::*field, const std::string& help) {
  Option<T> o{flagName, key, "", help, {}, {}, {}};
  o.set = [=](T& t, const std::string&) { t.*field = true; };
  o.get = [=](const T& t) { return nlohmann::json(t.*field); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_boolean()) throw std::runtime_error("\"" + key + "\" must be true or false");
    t.*field = j.get<bool>();
  };
  return o;
}

// A switch that turns a setting off (`--no-contact`): the field holds true unless the switch is given.
template <class T>
Option<T> unset(const std::string& flagName, const std::string& key, bool T::*field, const std::string& help) {
  Option<T> o{flagName, key, "", help, {}, {}, {}};
  o.set = [=](T& t, const std::string&) { t.*field = false; };
  o.get = [=](const T& t) { return nlohmann::json(!(t.*field)); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_boolean()) throw std::runtime_error("\"" + key + "\" must be true or false");
    t.*field = !j.get<bool>();
  };
  return o;
}

// A repeatable flag (`--view 0 --view 3`): every value in the order given; an array in the config.
template <class T>
Option<T> list(const std::string& flagName, const std::string& key, std::vector<std::string> T::*field, const std::string& arg,
               const std::string& help) {
  Option<T> o{flagName, key, arg, help, {}, {}, {}};
  o.repeatable = true;
  o.set = [=](T& t, const std::string& s) { (t.*field).push_back(s); };
  o.get = [=](const T& t) { return nlohmann::json(t.*field); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_array()) throw std::runtime_error("\"" + key + "\" must be an array of strings");
    std::vector<std::string> v;
    for (const auto& e : j) {
      if (!e.is_string()) throw std::runtime_error("\"" + key + "\" must be an array of strings");
      v.push_back(e.get<std::string>());
    }
    t.*field = v;
  };
  return o;
}

// A value with its own syntax (`--size 256x256`): `parse` checks and stores the text, `show` gives it back as text.
template <class T>
Option<T> custom(const std::string& flagName, const std::string& key, const std::string& arg, const std::string& help,
                 std::function<void(T&, const std::string&)> parse, std::function<std::string(const T&)> show) {
  Option<T> o{flagName, key, arg, help, {}, {}, {}};
  o.set = [=](T& t, const std::string& s) { parse(t, s); };
  o.get = [=](const T& t) { return nlohmann::json(show(t)); };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_string()) throw std::runtime_error("\"" + key + "\" must be a string");
    parse(t, j.get<std::string>());
  };
  return o;
}

// A color: white | black | R,G,B with components in [0, 1]; an array of three numbers in the config.
template <class T>
Option<T> color(const std::string& flagName, const std::string& key, glm::vec3 T::*field, const std::string& help) {
  auto check = [=](const std::string& what, const glm::vec3& c) {
    for (int k = 0; k < 3; ++k)
      if (!(c[k] >= 0.0f && c[k] <= 1.0f)) throw std::runtime_error(what + " components must be in [0, 1]");
  };
  Option<T> o{flagName, key, "COLOR", help, {}, {}, {}};
  o.set = [=](T& t, const std::string& s) {
    glm::vec3 c;
    if (s == "white") c = glm::vec3(1.0f);
    else if (s == "black") c = glm::vec3(0.0f);
    else {
      char comma1 = 0, comma2 = 0;
      std::istringstream in(s);
      if (!(in >> c.x >> comma1 >> c.y >> comma2 >> c.z) || comma1 != ',' || comma2 != ',' || !in.eof())
        throw std::runtime_error("flag " + flagName + " expects white, black or R,G,B; got '" + s + "'");
    }
    check("flag " + flagName, c);
    t.*field = c;
  };
  o.get = [=](const T& t) {
    const glm::vec3& c = t.*field;
    return nlohmann::json::array({c.x, c.y, c.z});
  };
  o.load = [=](T& t, const nlohmann::json& j) {
    if (!j.is_array() || j.size() != 3 || !j[0].is_number() || !j[1].is_number() || !j[2].is_number())
      throw std::runtime_error("\"" + key + "\" must be an array of three numbers");
    glm::vec3 c(j[0].get<float>(), j[1].get<float>(), j[2].get<float>());
    check("\"" + key + "\"", c);
    t.*field = c;
  };
  return o;
}

// The options of a member struct, as options of the enclosing struct (layers compose their tables).
template <class Outer, class Inner>
Table<Outer> lift(const Table<Inner>& inner, Inner Outer::*member) {
  Table<Outer> out;
  for (const auto& i : inner)
    out.push_back({i.flag, i.key, i.arg, i.help, [set = i.set, member](Outer& t, const std::string& s) { set(t.*member, s); },
                   [get = i.get, member](const Outer& t) { return get(t.*member); },
                   [load = i.load, member](Outer& t, const nlohmann::json& j) { load(t.*member, j); }, i.repeatable});
  return out;
}

template <class T>
Table<T> concat(Table<T> a, const Table<T>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// The usage lines: flag, placeholder, help and the default (from a default-constructed T).
template <class T>
std::string usage(const Table<T>& table, const T& defaults = T{}) {
  std::string out;
  for (const auto& o : table) {
    std::string head = "  " + o.flag + (o.isSwitch() ? "" : " " + o.arg);
    if (head.size() < 28) head.resize(28, ' ');
    else head += "\n" + std::string(28, ' ');
    const std::string shown = o.isSwitch() ? "" : detail::show(o.get(defaults));
    std::string def = o.repeatable ? " (repeatable)" : shown.empty() ? "" : " (" + shown + ")";
    out += head + " " + o.help + def + "\n";
  }
  return out;
}

// The same as a Markdown table (docs/cli.md): flag, default, what it does.
template <class T>
std::string markdown(const Table<T>& table, const T& defaults = T{}) {
  auto cell = [](std::string s) {
    for (size_t p = 0; (p = s.find('|', p)) != std::string::npos; p += 2) s.replace(p, 1, "\\|");
    return s;
  };
  std::string out = "| flag | default | what |\n|---|---|---|\n";
  for (const auto& o : table) {
    const std::string shown = o.isSwitch() ? "" : detail::show(o.get(defaults));
    const std::string def = o.repeatable ? "repeatable" : shown.empty() ? "" : "`" + cell(shown) + "`";
    out += "| `" + cell(o.flag + (o.isSwitch() ? "" : " " + o.arg)) + "` | " + def + " | " + cell(o.help) + " |\n";
  }
  return out;
}

template <class T>
nlohmann::json toJson(const Table<T>& table, const T& t) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& o : table) j[o.key] = o.get(t);
  return j;
}

// Reads every key of the table that `j` holds (keys it lacks keep their current value); `where` names the file.
template <class T>
void fromJson(const Table<T>& table, const nlohmann::json& j, T& t, const std::string& where) {
  if (!j.is_object()) throw std::runtime_error(where + ": expected a JSON object");
  for (const auto& o : table) {
    auto it = j.find(o.key);
    if (it == j.end()) continue;
    try {
      o.load(t, *it);
    } catch (const std::exception& e) {
      throw std::runtime_error(where + ": " + e.what());
    }
  }
}

}  // namespace splatrel::options
