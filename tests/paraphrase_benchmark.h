#pragma once
// The paraphrase benchmark (tests/fixtures/paraphrase_benchmark.tsv): top-1 class accuracy of a text encoder's
// nearest-class-when-near-enough on hand-written (phrase, intended class) pairs, and the false-match rate on
// distractors. Vocabularies: the four authored scenes' classes (assets/scenes/*.gltf, node extras "class") and
// the 3DSSG classes (third-party, read from ../shared/data/3dssg-vocab/classes.txt when present).
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "fields/supervision/class_match.h"

namespace splatrel::test {

struct ParaphraseItem {
  std::string vocabulary, phrase;
  std::set<std::string> accepted;  // empty: a distractor
  int line = 0;
};

struct ParaphraseResult {
  int positives = 0, correct = 0, distractors = 0, falseMatches = 0;
  float top1() const { return positives ? float(correct) / float(positives) : 0.0f; }
  float falseMatchRate() const { return distractors ? float(falseMatches) / float(distractors) : 0.0f; }
  std::vector<std::string> misses;  // "vocab: phrase -> got (sim), wanted a|b"
};

inline std::string sourcePath(const std::string& rel) { return (std::filesystem::path(SPLATREL_SOURCE_DIR) / rel).string(); }

inline std::string ssgClassesPath() {
  const char* e = std::getenv("SPLATREL_3DSSG_VOCAB");
  return e && *e ? std::string(e) + "/classes.txt" : sourcePath("../shared/data/3dssg-vocab/classes.txt");
}

inline std::vector<ParaphraseItem> loadParaphraseBenchmark(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open the paraphrase benchmark");
  std::vector<ParaphraseItem> items;
  std::string line;
  for (int n = 1; std::getline(f, line); ++n) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> cols;
    std::stringstream s(line);
    for (std::string c; std::getline(s, c, '\t');) cols.push_back(c);
    if (cols.size() != 3)
      throw std::runtime_error(path + ":" + std::to_string(n) + ": expected 3 tab-separated columns (vocabulary, phrase, classes)");
    ParaphraseItem it{cols[0], cols[1], {}, n};
    if (cols[2] != "-") {
      std::stringstream a(cols[2]);
      for (std::string c; std::getline(a, c, '|');) it.accepted.insert(c);
    }
    items.push_back(std::move(it));
  }
  return items;
}

// The classes of a scene (nodes' extras "class"), or of the 3DSSG list; empty when the 3DSSG file is absent.
inline std::vector<std::string> benchmarkVocabulary(const std::string& name) {
  std::set<std::string> out;
  if (name == "3dssg") {
    std::ifstream f(ssgClassesPath());
    for (std::string l; std::getline(f, l);)
      if (!l.empty() && l[0] != '#') out.insert(l);
  } else {
    const std::string p = sourcePath("assets/scenes/" + name + ".gltf");
    std::ifstream f(p);
    if (!f) throw std::runtime_error(p + ": cannot open the scene");
    const nlohmann::json g = nlohmann::json::parse(f);
    for (const auto& n : g.at("nodes"))
      if (n.contains("extras") && n["extras"].contains("class")) out.insert(n["extras"]["class"].get<std::string>());
  }
  return {out.begin(), out.end()};
}

// Items of vocabularies that could not be read are left out (the caller reports it).
inline ParaphraseResult runParaphraseBenchmark(TextEncoder& enc, const std::vector<ParaphraseItem>& items, float threshold = -1) {
  std::map<std::string, std::vector<std::string>> vocabs;
  ParaphraseResult r;
  for (const auto& it : items) {
    auto v = vocabs.find(it.vocabulary);
    if (v == vocabs.end()) {
      v = vocabs.emplace(it.vocabulary, benchmarkVocabulary(it.vocabulary)).first;
    }
    const std::vector<std::string>& names = v->second;
    if (names.empty()) continue;
    for (const auto& a : it.accepted)
      if (std::find(names.begin(), names.end(), a) == names.end())
        throw std::runtime_error("paraphrase benchmark line " + std::to_string(it.line) + ": '" + a + "' is no class of " + it.vocabulary);
    const ClassMatch best = nearestClass(enc, it.phrase, names);
    const float th = threshold < 0 ? nearEnoughThreshold(enc.id()) : threshold;
    const std::optional<ClassMatch> m =
        best.index >= 0 && (best.exact || best.similarity >= th) ? std::optional<ClassMatch>(best) : std::nullopt;
    const std::string got = best.name + " " + std::to_string(best.similarity).substr(0, 4);
    if (it.accepted.empty()) {
      ++r.distractors;
      if (m) ++r.falseMatches, r.misses.push_back(it.vocabulary + ": " + it.phrase + " -> " + got + " (a distractor)");
    } else {
      ++r.positives;
      if (m && it.accepted.count(m->name)) ++r.correct;
      else
        r.misses.push_back(it.vocabulary + ": " + it.phrase + " -> " + got + (m ? "" : " (refused)") + ", wanted " + *it.accepted.begin());
    }
  }
  return r;
}

}  // namespace splatrel::test
