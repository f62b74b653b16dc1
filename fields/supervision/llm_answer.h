#pragma once
// The parser of a multi-modal LLM's Set-of-Mark answer: relations between marks and the objects' names, tolerant of
// the formats models write.
#include <nlohmann/json.hpp>

#include <map>
#include <set>
#include <string>
#include <vector>

namespace splatrel {

// One related pair of an LLM answer: Set-of-Mark ids and the predicates said about subject -> object.
struct AnswerRelation {
  int subject = 0, object = 0;
  std::vector<std::string> predicates;  // lower case, trimmed, in the order given, no duplicates
};

// What survives parsing of one multi-modal LLM answer, and every problem found on the way.
struct LlmAnswer {
  std::map<int, std::string> objects;     // mark -> class
  std::vector<AnswerRelation> relations;  // one per (subject, object), sorted
  std::vector<std::string> problems;      // "SOURCE: field: what is wrong"
  bool readable = false;                  // a JSON or pseudo-JSON structure was found at all
  // {"objects": {mark: class}, "relationships_affordances": [{s_id, o_id, predicates}]} (predicates joined by ", ").
  nlohmann::json toJson() const;
};

// Parses a reply in the RelationField format and its real-world variants: code fences and prose around it,
// strict JSON or the prompt's pseudo-JSON, ids as 3, "3", "#3" or [3] (a list s_id keeps its first element),
// `predicates` as a comma-separated string or a list, the alias keys `predicate`, `relationship`,
// `relationships`, `affordance`, `affordances` for it, and `relationships`/`relations` for the list itself.
// Marks are checked against `validMarks` (empty = accept any positive id). Never throws.
LlmAnswer parseLlmAnswer(const std::string& text, const std::set<int>& validMarks, const std::string& source);

// Splits a predicate string on commas (and semicolons), trimming and lower-casing; empty parts are dropped.
std::vector<std::string> splitPredicates(const std::string& s);

}  // namespace splatrel
