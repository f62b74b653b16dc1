#pragma once
// A lenient JSON reader for model replies (unquoted keys, single quotes, trailing commas, assignments).
#include <nlohmann/json.hpp>

#include <string>

namespace splatrel {

// Reads the almost-JSON that language models write: strict JSON, or Python/pseudo-JSON with unquoted keys and
// words, single quotes, trailing commas, `name = value` assignments at the top level (the RelationField prompt's
// own example), containers whose items are `key: value` (an object, whatever its bracket) or bare values (an
// array), and bare words continuing the previous value after a comma ("predicates: next to, same as]").
// Bare words stay strings ("3", "#3", "true"). Never throws; returns null and sets `error` when nothing reads.
nlohmann::json parseRelaxedJson(const std::string& text, std::string* error);

}  // namespace splatrel
