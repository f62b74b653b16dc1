#pragma once
// "Nearest class when near enough": where a user's noun meets a scene's class names (segment, query --object,
// the viewer's object box), the nearest class by text embedding is taken when its cosine passes the encoder's
// threshold, and the answer names it ("saucer -> plate 0.81").
#include <optional>
#include <string>
#include <vector>

#include "fields/supervision/text_encoder.h"

namespace splatrel {

struct ClassMatch {
  int index = -1;        // into the class names; -1 when there are none
  std::string name;      // the class taken
  float similarity = 0;  // TextEncoder::similarity of the noun and the name (1 for the same name)
  bool exact = false;    // the noun is the class's name (case and spaces aside)
};

// The cosine a noun needs to take a class, per encoder (by its id): measured on the paraphrase benchmark
// (tests/fixtures/paraphrase_benchmark.tsv, docs/text_encoders.md) for hash and wordnet; 0.5 for the others.
float nearEnoughThreshold(const std::string& encoderId);

// Lower-case, words separated by one space ("  Sugar  Bowl" -> "sugar bowl").
std::string normalizedNoun(const std::string& text);

// The nearest class by the encoder's similarity(), whatever it is (an exact name first; ties: the first name).
ClassMatch nearestClass(TextEncoder& encoder, const std::string& noun, const std::vector<std::string>& names);

// The nearest class when its similarity reaches `threshold` (< 0: the encoder's nearEnoughThreshold), else nothing.
std::optional<ClassMatch> matchClass(TextEncoder& encoder, const std::string& noun, const std::vector<std::string>& names,
                                     float threshold = -1);

// The encoder to match nouns to class names with: wordnet when its files are readable (text to text: names are
// matched, not a field's features, so a run fitted with any encoder can use it), else `fallback`.
TextEncoder& classMatchingEncoder(TextEncoder& fallback);

// "saucer -> plate 0.81" ("plate" alone for an exact name).
std::string describeMatch(const std::string& noun, const ClassMatch& m);

}  // namespace splatrel
