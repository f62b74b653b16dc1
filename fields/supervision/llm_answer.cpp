#include "fields/supervision/llm_answer.h"

#include <algorithm>
#include <cctype>
#include <functional>
#include <map>

#include "fields/supervision/relaxed_json.h"

namespace splatrel {

using nlohmann::json;

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& in) {
  size_t a = 0, b = in.size();
  auto junk = [](char c) { return std::isspace(static_cast<unsigned char>(c)) || c == '"' || c == '\'' || c == '`'; };
  while (a < b && junk(in[a])) ++a;
  while (b > a && junk(in[b - 1])) --b;
  return in.substr(a, b - a);
}

// The text a model meant as its answer: the first fenced block that holds a brace, else the whole reply.
std::string unfence(const std::string& text) {
  size_t p = 0;
  while ((p = text.find("```", p)) != std::string::npos) {
    size_t bodyStart = text.find('\n', p);
    if (bodyStart == std::string::npos) break;
    size_t end = text.find("```", bodyStart);
    std::string body = text.substr(bodyStart + 1, end == std::string::npos ? std::string::npos : end - bodyStart - 1);
    if (body.find('{') != std::string::npos || body.find('[') != std::string::npos) return body;
    if (end == std::string::npos) break;
    p = end + 3;
  }
  return text;
}

// The first balanced {...} of the text (string-aware), for strict JSON with prose around it.
std::string firstObject(const std::string& t) {
  size_t a = t.find('{');
  if (a == std::string::npos) return "";
  int depth = 0;
  bool str = false;
  for (size_t i = a; i < t.size(); ++i) {
    char c = t[i];
    if (str) {
      if (c == '\\') ++i;
      else if (c == '"') str = false;
    } else if (c == '"') {
      str = true;
    } else if (c == '{') {
      ++depth;
    } else if (c == '}' && --depth == 0) {
      return t.substr(a, i - a + 1);
    }
  }
  return "";
}

// An id written as 3, 3.0, "3", "#3", "[3]", "mark 3", or a list whose first element is one of those.
bool readId(const json& v, int* id, std::string* why) {
  if (v.is_array()) {
    if (v.empty()) {
      *why = "empty list";
      return false;
    }
    return readId(v.front(), id, why);
  }
  if (v.is_number_integer() || v.is_number_unsigned()) {
    *id = v.get<int>();
    return true;
  }
  if (v.is_number_float()) {
    double d = v.get<double>();
    if (d != std::floor(d) || std::abs(d) > 1e6) {
      *why = "not an integer: " + v.dump();
      return false;
    }
    *id = int(d);
    return true;
  }
  if (!v.is_string()) {
    *why = "not an id: " + v.dump().substr(0, 40);
    return false;
  }
  std::string s = lower(trim(v.get<std::string>()));
  for (const char* prefix : {"mark", "tag", "id", "object", "#", "["})
    if (s.rfind(prefix, 0) == 0) s = trim(s.substr(std::string(prefix).size()));
  if (!s.empty() && s.front() == '#') s = s.substr(1);
  while (!s.empty() && (s.back() == ']' || s.back() == ')')) s.pop_back();
  if (s.empty() || s.size() > 6 || !std::all_of(s.begin(), s.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); })) {
    *why = "not an id: \"" + v.get<std::string>().substr(0, 40) + "\"";
    return false;
  }
  *id = std::stoi(s);
  return true;
}

const json* findKey(const json& o, std::initializer_list<const char*> keys) {
  if (!o.is_object()) return nullptr;
  for (const char* k : keys) {
    for (auto it = o.begin(); it != o.end(); ++it)
      if (lower(trim(it.key())) == k) return &it.value();
  }
  return nullptr;
}

std::string asText(const json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

}  // namespace

std::vector<std::string> splitPredicates(const std::string& s) {
  std::vector<std::string> out;
  std::string cur;
  auto flush = [&] {
    std::string t = lower(trim(cur));
    while (!t.empty() && (t.back() == '.' || t.back() == ']' || t.back() == '[')) t.pop_back();
    while (!t.empty() && (t.front() == '[')) t.erase(t.begin());
    t = trim(t);
    if (!t.empty() && std::find(out.begin(), out.end(), t) == out.end()) out.push_back(t);
    cur.clear();
  };
  for (char c : s) {
    if (c == ',' || c == ';') flush();
    else cur += c;
  }
  flush();
  return out;
}

json LlmAnswer::toJson() const {
  json objs = json::object();
  for (const auto& [m, c] : objects) objs[std::to_string(m)] = c;
  json rels = json::array();
  for (const auto& r : relations) {
    std::string joined;
    for (const auto& p : r.predicates) joined += (joined.empty() ? "" : ", ") + p;
    json e{{"s_id", r.subject}, {"o_id", r.object}, {"predicates", joined}};
    if (auto it = objects.find(r.subject); it != objects.end()) e["subject_class"] = it->second;
    if (auto it = objects.find(r.object); it != objects.end()) e["object_class"] = it->second;
    rels.push_back(e);
  }
  return json{{"objects", objs}, {"relationships_affordances", rels}};
}

namespace {
using Problem = std::function<void(const std::string& field, const std::string& what)>;
using ValidMark = std::function<bool(int)>;

// objects: {mark: class} or [{id, class}] or ["3: cup"]
void readObjects(const json& doc, const ValidMark& valid, const Problem& problem, LlmAnswer& a) {
  const json* objs = findKey(doc, {"objects", "object", "tags"});
  if (!objs) {
    problem("objects", "missing");
  } else if (objs->is_object()) {
    for (auto it = objs->begin(); it != objs->end(); ++it) {
      int id = 0;
      std::string why;
      if (it.key().rfind("_", 0) == 0) problem("objects", "unreadable entry " + asText(it.value()).substr(0, 40) + " (truncated?)");
      else if (!readId(json(it.key()), &id, &why)) problem("objects." + it.key(), why);
      else if (!valid(id)) problem("objects." + it.key(), "unknown mark " + std::to_string(id));
      else if (trim(asText(it.value())).empty()) problem("objects." + it.key(), "empty class");
      else a.objects[id] = lower(trim(asText(it.value())));
    }
  } else if (objs->is_array()) {
    for (size_t i = 0; i < objs->size(); ++i) {
      const json& e = (*objs)[i];
      const std::string f = "objects[" + std::to_string(i) + "]";
      const json* idv = findKey(e, {"id", "mark", "tag_id", "tag"});
      const json* cls = findKey(e, {"class", "class_name", "name", "label"});
      int id = 0;
      std::string why;
      if (idv && cls && readId(*idv, &id, &why)) {
        if (valid(id)) a.objects[id] = lower(trim(asText(*cls)));
        else problem(f, "unknown mark " + std::to_string(id));
      } else if (e.is_string() && e.get<std::string>().find(':') != std::string::npos) {
        std::string s = e.get<std::string>();
        size_t c = s.find(':');
        if (readId(json(s.substr(0, c)), &id, &why) && valid(id)) a.objects[id] = lower(trim(s.substr(c + 1)));
        else problem(f, why.empty() ? "unknown mark " + std::to_string(id) : why);
      } else {
        problem(f, why.empty() ? "expected {id, class}" : why);
      }
    }
  } else {
    problem("objects", "expected an object or a list");
  }
}

// relationships_affordances: a list (or the prompt's {[...], [...]}) of {s_id, o_id, predicates}; the predicates of
// one pair merged in order.
std::map<std::pair<int, int>, std::vector<std::string>> readRelations(const json& doc, const ValidMark& valid, const Problem& problem,
                                                                      LlmAnswer& a) {
  const json* rels = findKey(doc, {"relationships_affordances", "relationship_affordances", "relationships_and_affordances",
                                   "relationships", "relations", "affordances"});
  std::map<std::pair<int, int>, std::vector<std::string>> pairs;
  if (!rels) {
    problem("relationships_affordances", "missing");
  } else {
    std::vector<const json*> entries;
    if (rels->is_array())
      for (const auto& e : *rels) entries.push_back(&e);
    else if (rels->is_object())
      for (auto it = rels->begin(); it != rels->end(); ++it) entries.push_back(&it.value());
    else problem("relationships_affordances", "expected a list");
    for (size_t i = 0; i < entries.size(); ++i) {
      const json& e = *entries[i];
      const std::string f = "relationships_affordances[" + std::to_string(i) + "]";
      if (!e.is_object()) {
        problem(f, "expected an object, got " + e.dump().substr(0, 40));
        continue;
      }
      const json* sv = findKey(e, {"s_id", "subject_id", "sid", "subject"});
      const json* ov = findKey(e, {"o_id", "object_id", "oid", "object"});
      const json* pv = findKey(e, {"predicates", "predicate", "relationship", "relationships", "relation", "affordance", "affordances"});
      int s = 0, o = 0;
      std::string why;
      if (!sv) {
        problem(f + ".s_id", "missing");
        continue;
      }
      if (!ov) {
        problem(f + ".o_id", "missing");
        continue;
      }
      if (!readId(*sv, &s, &why)) {
        problem(f + ".s_id", why);
        continue;
      }
      if (!readId(*ov, &o, &why)) {
        problem(f + ".o_id", why);
        continue;
      }
      if (!valid(s)) {
        problem(f + ".s_id", "unknown mark " + std::to_string(s));
        continue;
      }
      if (!valid(o)) {
        problem(f + ".o_id", "unknown mark " + std::to_string(o));
        continue;
      }
      if (s == o) {
        problem(f, "subject and object are the same mark " + std::to_string(s));
        continue;
      }
      if (!pv) {
        problem(f + ".predicates", "missing");
        continue;
      }
      std::vector<std::string> preds;
      if (pv->is_array()) {
        for (const auto& p : *pv)
          for (const auto& q : splitPredicates(asText(p))) preds.push_back(q);
      } else {
        preds = splitPredicates(asText(*pv));
      }
      if (preds.empty()) {
        problem(f + ".predicates", "empty");
        continue;
      }
      auto& dst = pairs[{s, o}];
      for (const auto& p : preds)
        if (std::find(dst.begin(), dst.end(), p) == dst.end()) dst.push_back(p);
      // The classes a relation names fill in objects the model forgot to list.
      for (auto [id, key] : {std::pair{s, "subject_class"}, std::pair{o, "object_class"}})
        if (!a.objects.count(id))
          if (const json* c = findKey(e, {key}); c && !trim(asText(*c)).empty()) a.objects[id] = lower(trim(asText(*c)));
    }
  }
  return pairs;
}
}  // namespace

LlmAnswer parseLlmAnswer(const std::string& text, const std::set<int>& validMarks, const std::string& source) {
  LlmAnswer a;
  auto problem = [&](const std::string& field, const std::string& what) { a.problems.push_back(source + ": " + field + ": " + what); };
  try {
    const std::string body = unfence(text);
    json doc;
    std::string obj = firstObject(body);
    if (!obj.empty()) doc = json::parse(obj, nullptr, false);
    if (doc.is_discarded() || !doc.is_object() ||
        (!findKey(doc, {"objects"}) && !findKey(doc, {"relationships_affordances", "relationships", "relations"}))) {
      std::string err;
      doc = parseRelaxedJson(body, &err);
      if (doc.is_null()) {
        problem("reply", "no JSON object found (" + err + ")");
        return a;
      }
    }
    auto valid = [&](int id) { return id > 0 && (validMarks.empty() || validMarks.count(id)); };

    readObjects(doc, valid, problem, a);
    const auto pairs = readRelations(doc, valid, problem, a);
    for (auto& [k, p] : pairs) a.relations.push_back({k.first, k.second, p});
    a.readable = true;
  } catch (const std::exception& e) {
    problem("reply", std::string("unreadable (") + e.what() + ")");
  }
  return a;
}

}  // namespace splatrel
