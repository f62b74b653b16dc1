#include "fields/supervision/wordnet_encoder.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>

namespace splatrel {

namespace {

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

std::vector<std::string> tokens(const std::string& t) {
  std::vector<std::string> words;
  std::string cur;
  for (char c : t + " ") {
    if (std::isalnum(static_cast<unsigned char>(c))) cur += char(std::tolower(static_cast<unsigned char>(c)));
    else if (!cur.empty()) words.push_back(cur), cur.clear();
  }
  return words;
}

// Words that end a relation phrase ("standing on", "bigger than", "part of", "leaning against").
bool preposition(const std::string& w) {
  static const std::set<std::string> p = {"on",    "in",    "at",     "to",   "of",     "by",    "than",    "as",
                                          "with",  "from",  "into",   "onto", "over",   "under", "against", "behind",
                                          "above", "below", "beside", "near", "inside", "upon",  "off"};
  return p.count(w) > 0;
}

// Bare relation words: WordNet's noun senses of these are positions or acts, not objects.
bool spatialWord(const std::string& w) {
  static const std::set<std::string> s = {"left", "right", "front",  "behind", "back",    "cover", "none",   "above", "below",  "under",
                                          "over", "near",  "beside", "inside", "outside", "top",   "bottom", "same",  "between"};
  return s.count(w) > 0;
}

bool dropped(const std::string& w) {
  static const std::set<std::string> d = {"a",   "an",  "the", "this",  "that", "these", "those", "some", "my", "your", "his",
                                          "her", "its", "our", "their", "and",  "or",    "is",    "are",  "be", "it"};
  return d.count(w) > 0;
}

// Sense weight by lexicographer file: the scenes hold artifacts; food, plants and natural objects come next.
float kindPrior(uint8_t lexFile, float other) {
  switch (lexFile) {
    case 6:
      return 1.0f;  // noun.artifact
    case 3:
    case 13:
    case 20:
      return 0.7f;  // tops (plant, animal), food, plant
    case 17:
    case 27:
      return 0.5f;  // natural object, substance
    case 5:
    case 15:
    case 25:
      return 0.25f;  // animal, location, shape
    default:
      return other;
  }
}

}  // namespace

// ---- the encoder --------------------------------------------------------------------------------

std::string WordNetTextEncoder::defaultDir() {
  const char* e = std::getenv("SPLATREL_WORDNET_DIR");
  return e && *e ? e : "/usr/share/wordnet";
}

WordNetTextEncoder::WordNetTextEncoder(const std::string& dir, WordNetEncoderOptions options)
    : wn_(WordNetNouns::shared(dir)), options_(options), lexical_(512, 2) {
  if (options_.semanticDim < 8) throw std::runtime_error("wordnet text encoder: semantic dimension must be at least 8");
  if (!(options_.semanticShare >= 0 && options_.semanticShare <= 1))
    throw std::runtime_error("wordnet text encoder: semantic share must be in [0, 1]");
}

std::string WordNetTextEncoder::id() const {
  const WordNetEncoderOptions d;
  const bool custom = options_.semanticShare != d.semanticShare || options_.hypernymDecay != d.hypernymDecay ||
                      options_.hypernymSteps != d.hypernymSteps || options_.genericDepth != d.genericDepth ||
                      options_.modifierWeight != d.modifierWeight || options_.semanticDim != d.semanticDim ||
                      options_.glossWeight != d.glossWeight || options_.senseCountPower != d.senseCountPower ||
                      options_.senseRankPower != d.senseRankPower || options_.otherKinds != d.otherKinds;
  std::string s = "wordnet-v1-" + std::to_string(dim()) + "-wn" + wn_->version();
  if (custom) {
    char b[160];
    std::snprintf(b, sizeof b, "-s%.3g-d%.3g-h%d-g%d-m%.3g-gl%.3g-c%.3g-r%.3g-o%.3g-D%d", options_.semanticShare, options_.hypernymDecay,
                  options_.hypernymSteps, options_.genericDepth, options_.modifierWeight, options_.glossWeight, options_.senseCountPower,
                  options_.senseRankPower, options_.otherKinds, options_.semanticDim);
    s += b;
  }
  return s;
}

std::vector<std::string> WordNetTextEncoder::nouns(const std::string& text) const {
  const std::vector<std::string> w = tokens(text);
  if (w.empty() || preposition(w.back()) || (w.size() == 1 && spatialWord(w[0]))) return {};
  // Greedy longest units: a WordNet collocation (up to 4 words, "chest_of_drawers"), a closed compound of two
  // words ("door frame" -> "doorframe"), else the word.
  std::vector<std::string> units;
  for (size_t i = 0; i < w.size();) {
    size_t taken = 1;
    std::string unit = w[i];
    for (size_t n = std::min<size_t>(4, w.size() - i); n >= 2; --n) {
      std::string joined = w[i];
      for (size_t k = 1; k < n; ++k) joined += "_" + w[i + k];
      std::string l = wn_->lemma(joined);
      if (l.empty() && n == 2 && w[i].size() >= 3 && w[i + 1].size() >= 3) l = wn_->lemma(w[i] + w[i + 1]);
      if (!l.empty()) {
        unit = l, taken = n;
        break;
      }
    }
    units.push_back(unit);
    i += taken;
  }
  // "X of Y" names an X of the Y: Y modifies X, as in "Y X" (the head is last).
  std::vector<std::string> out;
  auto of = std::find(units.begin(), units.end(), "of");
  std::vector<std::string> ordered(of == units.end() ? units.begin() : of + 1, units.end());
  if (of != units.end()) ordered.insert(ordered.end(), units.begin(), of);
  for (const auto& u : ordered)
    if (!dropped(u) && !preposition(u)) out.push_back(u);
  return out;
}

const std::vector<WordNetTextEncoder::Sense>& WordNetTextEncoder::senses(const std::string& word) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto cached = senseCache_.find(word);
  if (cached != senseCache_.end()) return cached->second;
  std::vector<Sense>& out = senseCache_[word];
  const std::string lemma = wn_->lemma(word);
  const auto& offsets = wn_->senses(lemma);
  double total = 0, top = 0;
  for (size_t i = 0; i < offsets.size(); ++i) {
    const auto* s = wn_->synset(offsets[i]);
    if (!s) continue;
    Sense sense;
    sense.offset = offsets[i];
    sense.weight = kindPrior(s->lexFile, options_.otherKinds) *
                   std::pow(wn_->senseCount(lemma, i + 1) + 1.0, double(options_.senseCountPower)) /
                   std::pow(double(i + 1), double(options_.senseRankPower));
    // Breadth-first up the hypernyms; a synset reached on several paths keeps its shortest.
    sense.ancestors[offsets[i]] = 0;
    std::vector<uint32_t> frontier{offsets[i]};
    for (int d = 1; d <= options_.hypernymSteps && !frontier.empty(); ++d) {
      std::vector<uint32_t> next;
      for (uint32_t o : frontier)
        if (const auto* p = wn_->synset(o))
          for (uint32_t h : p->hypernyms)
            if (sense.ancestors.emplace(h, d).second) next.push_back(h);
      frontier = std::move(next);
    }
    for (const auto& [o, d] : sense.ancestors) {
      const auto* p = wn_->synset(o);
      if (p && p->depth >= options_.genericDepth) sense.features["wn:" + std::to_string(o)] += std::pow(double(options_.hypernymDecay), d);
    }
    // Extended gloss overlap (Banerjee and Pedersen): the synset's words and the nouns of its definition, so
    // "cupboard" (a storage space in WordNet, "... or cabinet used for storage") meets "cabinet".
    if (options_.glossWeight > 0) {
      std::set<std::string> bag(s->words.begin(), s->words.end());
      for (const std::string& g : tokens(s->gloss)) {
        if (dropped(g) || preposition(g) || g.size() < 3) continue;
        const std::string l = wn_->lemma(g);
        if (!l.empty()) bag.insert(l);
      }
      for (const auto& b : bag) sense.features["g:" + b] += options_.glossWeight / std::sqrt(double(bag.size()));
    }
    double n = 0;
    for (const auto& [k, f] : sense.features) n += f * f;
    for (auto& [k, f] : sense.features) f /= std::sqrt(n);
    total += sense.weight;
    top = std::max(top, sense.weight);
    out.push_back(std::move(sense));
  }
  for (auto& s : out) s.relative = s.weight / top, s.weight /= total;
  return out;
}

double WordNetTextEncoder::nounSimilarity(const std::string& a, const std::string& b) const {
  if (a == b) return 1.0;
  const auto& sa = senses(a);
  const auto& sb = senses(b);
  double best = 0;
  for (const auto& x : sa)
    for (const auto& y : sb) {
      double s = 0;
      auto isa = [&](const Sense& lower, const Sense& upper) {
        auto it = lower.ancestors.find(upper.offset);
        const auto* u = wn_->synset(upper.offset);
        return it != lower.ancestors.end() && it->second <= options_.isaSteps && (it->second == 0 || (u && u->depth >= options_.isaDepth))
                   ? it->second
                   : -1;
      };
      const int up = isa(x, y), down = isa(y, x);
      if (up >= 0 || down >= 0) s = std::pow(double(options_.isaStep), up >= 0 ? up : down);  // same synset: 0 steps
      else {
        double dot = 0;
        for (const auto& [k, f] : x.features) {
          auto it = y.features.find(k);
          if (it != y.features.end()) dot += f * it->second;
        }
        s = options_.siblingScale * dot;
      }
      const double p = options_.sensePriorPower;
      best = std::max(best, s * std::pow(x.relative, p) * std::pow(y.relative, p));
    }
  return best;
}

std::vector<float> WordNetTextEncoder::semantic(const std::vector<std::string>& ns) const {
  std::vector<float> out(size_t(options_.semanticDim), 0.0f);
  for (size_t u = 0; u < ns.size(); ++u) {
    std::map<std::string, double> features;
    for (const auto& s : senses(ns[u]))
      for (const auto& [k, f] : s.features) features[k] += s.weight * f;
    std::vector<float> v(out.size(), 0.0f);
    double n = 0;
    for (const auto& [key, f] : features) {
      const uint64_t h = fnv1a(key);
      v[size_t(h % v.size())] += float((h >> 63) ? -f : f);
    }
    for (float x : v) n += double(x) * x;
    if (n <= 0) continue;
    const float k = float((u + 1 == ns.size() ? 1.0 : options_.modifierWeight) / std::sqrt(n));
    for (size_t i = 0; i < v.size(); ++i) out[i] += k * v[i];
  }
  return out;
}

std::vector<std::vector<float>> WordNetTextEncoder::encode(const std::vector<std::string>& texts) {
  std::vector<std::vector<float>> out;
  out.reserve(texts.size());
  const auto lex = lexical_.encode(texts);
  for (size_t t = 0; t < texts.size(); ++t) {
    std::vector<float> v = lex[t];
    std::vector<float> s = semantic(nouns(texts[t]));
    double n = 0;
    for (float x : s) n += double(x) * x;
    if (n > 0) {
      const float a = std::sqrt(1.0f - options_.semanticShare), b = float(std::sqrt(options_.semanticShare / n));
      for (float& x : v) x *= a;
      for (float x : s) v.push_back(b * x);
    } else {
      v.resize(v.size() + s.size(), 0.0f);
    }
    out.push_back(std::move(v));
  }
  return out;
}

float WordNetTextEncoder::similarity(const std::string& a, const std::string& b) {
  const auto lex = lexical_.encode({a, b});
  const float lexical = cosineSimilarity(lex[0], lex[1]);
  const auto na = nouns(a), nb = nouns(b);
  auto known = [&](const std::vector<std::string>& n) { return !n.empty() && !senses(n.back()).empty(); };
  if (!known(na) || !known(nb)) return lexical;  // nothing WordNet can say: the hash encoder's answer
  const double head = nounSimilarity(na.back(), nb.back());
  // Modifiers count a quarter (modifierWeight 0.35 of 1.35): both bare, alike; one side only, half; both, their
  // best pair. So two unrelated bare nouns score 0.26 x semanticShare: nearEnoughThreshold sits above it.
  double mod = na.size() == 1 && nb.size() == 1 ? 1.0 : na.size() == 1 || nb.size() == 1 ? 0.5 : 0.0;
  for (size_t i = 0; i + 1 < na.size(); ++i)
    for (size_t j = 0; j + 1 < nb.size(); ++j) mod = std::max(mod, nounSimilarity(na[i], nb[j]));
  const double m = options_.modifierWeight;
  const double semantic = (head + m * mod) / (1 + m);
  return float((1 - options_.semanticShare) * lexical + options_.semanticShare * semantic);
}

}  // namespace splatrel
