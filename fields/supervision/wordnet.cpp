#include "fields/supervision/wordnet.h"

#include <cctype>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>

namespace splatrel {

namespace {
std::ifstream openOrThrow(const std::string& path) {
  std::ifstream f(path);
  if (!f)
    throw std::runtime_error(path +
                             ": cannot open the WordNet file (install Debian's wordnet-base, or point $SPLATREL_WORDNET_DIR or "
                             "--text-encoder wordnet:DIR at a WordNet 3.0 dict folder)");
  return f;
}
}  // namespace

// ---- the database -------------------------------------------------------------------------------

WordNetNouns::WordNetNouns(const std::string& dir) {
  const std::string indexPath = dir + "/index.noun", dataPath = dir + "/data.noun", excPath = dir + "/noun.exc";
  std::string line;
  {
    std::ifstream f = openOrThrow(indexPath);
    size_t lineNo = 0;
    while (std::getline(f, line)) {
      ++lineNo;
      if (line.empty() || line[0] == ' ') continue;  // the license header
      // lemma pos synset_cnt p_cnt [ptr_symbol...] sense_cnt tagsense_cnt synset_offset...
      std::istringstream s(line);
      std::string lemma, pos;
      size_t synsetCount = 0, pointerCount = 0, senseCount = 0, tagged = 0;
      if (!(s >> lemma >> pos >> synsetCount >> pointerCount))
        throw std::runtime_error(indexPath + ":" + std::to_string(lineNo) + ": not an index line (lemma pos synset_cnt p_cnt ...)");
      std::string tok;
      for (size_t k = 0; k < pointerCount; ++k) s >> tok;
      s >> senseCount >> tagged;
      std::vector<uint32_t> offs;
      for (size_t k = 0; k < synsetCount; ++k) {
        unsigned long o = 0;
        if (!(s >> o))
          throw std::runtime_error(indexPath + ":" + std::to_string(lineNo) + ": field synset_offset missing for '" + lemma + "'");
        offs.push_back(uint32_t(o));
      }
      index_[lemma] = std::move(offs);
    }
    if (index_.empty()) throw std::runtime_error(indexPath + ": no lemmas (not a WordNet index.noun)");
  }
  {
    std::ifstream f = openOrThrow(dataPath);
    size_t lineNo = 0;
    while (std::getline(f, line)) {
      ++lineNo;
      if (line.empty()) continue;
      if (line[0] == ' ') {
        const size_t v = line.find("WordNet ");
        if (version_.empty() && v != std::string::npos) {
          std::istringstream s(line.substr(v + 8));
          s >> version_;
        }
        continue;
      }
      // offset lex_filenum ss_type w_cnt(hex) [word lex_id]... p_cnt [symbol offset pos source/target]... | gloss
      std::istringstream s(line.substr(0, line.find('|')));
      unsigned long off = 0;
      int lex = 0;
      std::string type, wcnt;
      if (!(s >> off >> lex >> type >> wcnt)) throw std::runtime_error(dataPath + ":" + std::to_string(lineNo) + ": not a synset line");
      const long words = std::strtol(wcnt.c_str(), nullptr, 16);
      Synset syn;
      syn.lexFile = uint8_t(lex);
      std::string tok;
      for (long k = 0; k < 2 * words; ++k) {
        s >> tok;
        if (k % 2) continue;
        for (char& c : tok) c = char(std::tolower(static_cast<unsigned char>(c)));
        syn.words.push_back(tok.substr(0, tok.find('(')));  // "Monitor(a)" markers
      }
      size_t pointers = 0;
      if (!(s >> pointers)) throw std::runtime_error(dataPath + ":" + std::to_string(lineNo) + ": field p_cnt missing");
      const size_t bar = line.find('|');
      if (bar != std::string::npos) {
        syn.gloss = line.substr(bar + 1);
        syn.gloss = syn.gloss.substr(0, std::min(syn.gloss.find(';'), syn.gloss.find('"')));
      }
      for (size_t k = 0; k < pointers; ++k) {
        std::string sym, pos, st;
        unsigned long target = 0;
        if (!(s >> sym >> target >> pos >> st))
          throw std::runtime_error(dataPath + ":" + std::to_string(lineNo) + ": pointer " + std::to_string(k) + " truncated");
        if ((sym == "@" || sym == "@i") && pos == "n") syn.hypernyms.push_back(uint32_t(target));
      }
      synsets_[uint32_t(off)] = std::move(syn);
    }
    if (synsets_.empty()) throw std::runtime_error(dataPath + ": no synsets (not a WordNet data.noun)");
  }
  // Depths: shortest path to a root, by rounds of relaxation (the hierarchy is a DAG of depth < 20).
  for (auto& [o, s] : synsets_) s.depth = s.hypernyms.empty() ? 0 : 255;
  for (bool changed = true; changed;) {
    changed = false;
    for (auto& [o, s] : synsets_)
      for (uint32_t h : s.hypernyms) {
        auto it = synsets_.find(h);
        if (it != synsets_.end() && it->second.depth != 255 && it->second.depth + 1 < s.depth)
          s.depth = uint8_t(it->second.depth + 1), changed = true;
      }
  }
  {
    std::ifstream f = openOrThrow(excPath);
    while (std::getline(f, line)) {
      std::istringstream s(line);
      std::string inflected, base;
      if (s >> inflected >> base) exceptions_.emplace(inflected, base);
    }
  }
  // cntlist.rev: "lemma%1:lex:id:: sense_number count" (1 = noun); optional, the index order already ranks senses.
  std::ifstream c(dir + "/cntlist.rev");
  while (c && std::getline(c, line)) {
    const size_t pct = line.find('%');
    if (pct == std::string::npos || line.compare(pct, 3, "%1:") != 0) continue;
    std::istringstream s(line.substr(line.find(' ')));
    size_t sense = 0;
    int count = 0;
    if (!(s >> sense >> count) || sense == 0 || sense > 200) continue;
    auto& v = counts_[line.substr(0, pct)];
    if (v.size() < sense) v.resize(sense, 0);
    v[sense - 1] = count;
  }
  if (version_.empty()) version_ = "unknown";
}

std::shared_ptr<const WordNetNouns> WordNetNouns::shared(const std::string& dir) {
  static std::mutex mu;
  static std::map<std::string, std::shared_ptr<const WordNetNouns>> loaded;
  std::lock_guard<std::mutex> lock(mu);
  auto& p = loaded[dir];
  if (!p) p = std::make_shared<const WordNetNouns>(dir);
  return p;
}

std::string WordNetNouns::lemma(const std::string& word) const {
  if (index_.count(word)) return word;
  auto ex = exceptions_.find(word);
  if (ex != exceptions_.end() && index_.count(ex->second)) return ex->second;
  // morphy's noun rules, on the last word of a collocation
  static const std::pair<const char*, const char*> rules[] = {{"ses", "s"},   {"xes", "x"},   {"zes", "z"}, {"ches", "ch"},
                                                              {"shes", "sh"}, {"men", "man"}, {"ies", "y"}, {"s", ""}};
  for (const auto& [suf, rep] : rules) {
    const size_t n = std::strlen(suf);
    if (word.size() > n + 1 && word.compare(word.size() - n, n, suf) == 0) {
      const std::string base = word.substr(0, word.size() - n) + rep;
      if (index_.count(base)) return base;
    }
  }
  return {};
}

const std::vector<uint32_t>& WordNetNouns::senses(const std::string& lemma) const {
  static const std::vector<uint32_t> none;
  auto it = index_.find(lemma);
  return it == index_.end() ? none : it->second;
}

int WordNetNouns::senseCount(const std::string& lemma, size_t sense) const {
  auto it = counts_.find(lemma);
  return it == counts_.end() || sense == 0 || sense > it->second.size() ? 0 : it->second[sense - 1];
}

const WordNetNouns::Synset* WordNetNouns::synset(uint32_t offset) const {
  auto it = synsets_.find(offset);
  return it == synsets_.end() ? nullptr : &it->second;
}

}  // namespace splatrel
