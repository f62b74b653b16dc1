#include "fields/supervision/class_match.h"

#include <cctype>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include "fields/supervision/wordnet_encoder.h"

namespace splatrel {

float nearEnoughThreshold(const std::string& encoderId) {
  // wordnet: similarity() of two unrelated bare nouns is 0.22; 0.30 keeps distractors under 10% on the benchmark.
  if (encoderId.rfind("wordnet-", 0) == 0) return 0.30f;
  return 0.5f;  // hash (what segment used before), and embedding models
}

std::string normalizedNoun(const std::string& text) {
  std::string o;
  bool space = false;
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (std::isspace(c)) {
      space = !o.empty();
      continue;
    }
    if (space) o += ' ', space = false;
    o += char(std::tolower(c));
  }
  return o;
}

ClassMatch nearestClass(TextEncoder& encoder, const std::string& noun, const std::vector<std::string>& names) {
  ClassMatch m;
  const std::string want = normalizedNoun(noun);
  for (size_t c = 0; c < names.size(); ++c)
    if (normalizedNoun(names[c]) == want) return ClassMatch{int(c), names[c], 1.0f, true};
  if (names.empty()) return m;
  for (size_t c = 0; c < names.size(); ++c) {
    const float v = encoder.similarity(noun, names[c]);
    if (m.index < 0 || v > m.similarity) m = ClassMatch{int(c), names[c], v, false};
  }
  return m;
}

std::optional<ClassMatch> matchClass(TextEncoder& encoder, const std::string& noun, const std::vector<std::string>& names,
                                     float threshold) {
  if (threshold < 0) threshold = nearEnoughThreshold(encoder.id());
  ClassMatch m = nearestClass(encoder, noun, names);
  if (m.index < 0 || (!m.exact && m.similarity < threshold)) return std::nullopt;
  return m;
}

TextEncoder& classMatchingEncoder(TextEncoder& fallback) {
  static const std::unique_ptr<TextEncoder> wordnet = []() -> std::unique_ptr<TextEncoder> {
    try {
      return std::make_unique<WordNetTextEncoder>();
    } catch (const std::runtime_error&) {
      return nullptr;  // no WordNet here: the run's own encoder matches (as before wordnet existed)
    }
  }();
  return wordnet ? *wordnet : fallback;
}

std::string describeMatch(const std::string& noun, const ClassMatch& m) {
  if (m.exact) return m.name;
  char b[32];
  std::snprintf(b, sizeof b, " %.2f", m.similarity);
  return normalizedNoun(noun) + " -> " + m.name + b;
}

}  // namespace splatrel
