#include "fields/supervision/relaxed_json.h"

#include <cctype>
#include <stdexcept>

namespace splatrel {

namespace {

using nlohmann::json;

// A recursive-descent reader over the relaxed grammar; depth-limited so junk cannot overflow the stack.
class RelaxedReader {
 public:
  explicit RelaxedReader(const std::string& s) : s_(s) {}

  json document() {
    skipSpace();
    json top = json::object();
    bool any = false;
    while (pos_ < s_.size()) {
      size_t start = pos_;
      if (peek() == '{' || peek() == '[') {  // a bare container: the document itself or one of its values
        json v = container(0);
        if (!any && (v.is_object())) {
          for (auto& [k, val] : v.items()) top[k] = val;
        } else {
          top["_" + std::to_string(top.size())] = v;
        }
        any = true;
      } else {
        std::string name = bareWord(":={[\n");
        skipSpace();
        if ((peek() == '=' || peek() == ':') && !name.empty()) {
          ++pos_;
          skipSpace();
          top[trim(name)] = value(0, ",\n");
          any = true;
        }
      }
      skipSpace();
      while (pos_ < s_.size() && (peek() == ',' || peek() == ';')) ++pos_, skipSpace();
      if (pos_ == start) ++pos_;  // never stall on an unexpected character
    }
    if (!any) throw std::runtime_error("no object or assignment found");
    return top;
  }

 private:
  static constexpr int kMaxDepth = 64;
  const std::string& s_;
  size_t pos_ = 0;

  char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }
  void skipSpace() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
  }
  static std::string trim(const std::string& in) {
    size_t a = 0, b = in.size();
    while (a < b && std::isspace(static_cast<unsigned char>(in[a]))) ++a;
    while (b > a && std::isspace(static_cast<unsigned char>(in[b - 1]))) --b;
    return in.substr(a, b - a);
  }
  std::string bareWord(const char* stops) {
    size_t a = pos_;
    while (pos_ < s_.size()) {
      char c = s_[pos_];
      bool stop = c == '"' || c == '\'' || c == '{' || c == '}' || c == '[' || c == ']';
      for (const char* p = stops; *p && !stop; ++p) stop = c == *p;
      if (stop) break;
      ++pos_;
    }
    return s_.substr(a, pos_ - a);
  }
  std::string quoted() {
    char q = s_[pos_++];
    std::string out;
    while (pos_ < s_.size() && s_[pos_] != q) {
      char c = s_[pos_++];
      if (c == '\\' && pos_ < s_.size()) {
        char e = s_[pos_++];
        switch (e) {
          case 'n':
            out += '\n';
            break;
          case 't':
            out += '\t';
            break;
          case 'u':
            out += '?';
            pos_ = std::min(s_.size(), pos_ + 4);
            break;  // non-ASCII is not needed in answers
          default:
            out += e;
        }
      } else {
        out += c;
      }
    }
    if (pos_ < s_.size()) ++pos_;
    return out;
  }
  // One value; a bare word ends at a comma, a closing bracket or one of `stops`.
  json value(int depth, const char* stops) {
    skipSpace();
    char c = peek();
    if (c == '{' || c == '[') return container(depth + 1);
    if (c == '"' || c == '\'') {
      std::string q = quoted();
      return q;
    }
    std::string w = trim(bareWord(stops));
    return w;
  }
  json container(int depth) {
    if (depth > kMaxDepth) throw std::runtime_error("nesting too deep");
    const char open = s_[pos_++];
    const char close = open == '{' ? '}' : ']';
    json obj = json::object(), arr = json::array();
    std::string lastKey;
    bool lastWasKeyed = false;
    while (true) {
      skipSpace();
      if (pos_ >= s_.size()) break;  // truncated: keep what was read
      char c = peek();
      if (c == close || c == '}' || c == ']') {
        ++pos_;
        break;
      }
      if (c == ',') {
        ++pos_;
        continue;
      }
      size_t start = pos_;
      json key;
      const bool wasQuoted = c == '"' || c == '\'';
      if (wasQuoted) key = quoted();
      else if (c == '{' || c == '[') key = container(depth + 1);
      else key = trim(bareWord(":,\n"));
      skipSpace();
      if (peek() == ':' && key.is_string()) {
        ++pos_;
        lastKey = key.get<std::string>();
        obj[lastKey] = value(depth, ",");
        lastWasKeyed = true;
      } else if (lastWasKeyed && !wasQuoted && key.is_string() && obj[lastKey].is_string()) {
        // "predicates: next to, same as": a bare word after a keyed word continues that value.
        std::string k = key.get<std::string>();
        if (!k.empty()) obj[lastKey] = obj[lastKey].get<std::string>() + ", " + k;
      } else if (!(key.is_string() && key.get<std::string>().empty())) {
        arr.push_back(key);
      }
      if (pos_ == start) ++pos_;
    }
    if (!obj.empty()) {
      for (size_t i = 0; i < arr.size(); ++i) obj["_" + std::to_string(i)] = arr[i];
      return obj;
    }
    return arr;
  }
};

}  // namespace

nlohmann::json parseRelaxedJson(const std::string& text, std::string* error) {
  try {
    RelaxedReader r(text);
    return r.document();
  } catch (const std::exception& e) {
    if (error) *error = e.what();
    return nullptr;
  }
}

}  // namespace splatrel
