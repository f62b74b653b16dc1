#pragma once
// `wordnet`: a lexical-semantic text encoder from Princeton WordNet 3.0 (Debian's wordnet-base, read at run time).
// docs/text_encoders.md says how it works, what it measured and what it cannot relate.
#include <cstdint>
#include <map>
#include <mutex>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

#include "fields/supervision/text_encoder.h"
#include "fields/supervision/wordnet.h"

namespace splatrel {

// The encoder's weights (the defaults are the measured ones; the id names any other setting).
struct WordNetEncoderOptions {
  float semanticShare = 0.85f;   // cos = (1 - share) cos_lexical + share cos_semantic (both halves unit length)
  float hypernymDecay = 0.85f;   // weight per hypernym step
  int hypernymSteps = 8;         // steps followed up from each sense
  int genericDepth = 5;          // synsets shallower than this ('object', 'artifact') carry nothing
  float modifierWeight = 0.35f;  // a modifier noun ("coffee" in "coffee cup") against the head's 1
  float glossWeight = 0.5f;      // the sense's synonyms and the nouns of its definition ("cupboard: ... cabinet")
  float senseCountPower = 0.5f;  // sense weight ~ kind prior x (tagged count + 1)^power / rank^rankPower
  float senseRankPower = 0.5f;
  float otherKinds = 0.1f;        // kind prior of senses other than artifacts, food, plants, natural objects
  float isaStep = 0.9f;           // similarity(): a sense k hypernym steps from the other's, isaStep^k ...
  int isaSteps = 4;               // ... for k up to isaSteps and a hypernym at least isaDepth deep ('object',
  int isaDepth = 6;               // 'device' are no answer)
  float siblingScale = 0.25f;     // similarity(): other sense pairs, this times their vectors' cosine
  float sensePriorPower = 0.25f;  // similarity(): a pair counts (weight / the lemma's top weight)^power of each side
  int semanticDim = 2048;
};

// Vector = [lexical | semantic]: the hash encoder's 512 features of the phrase, and hashed WordNet features of its
// nouns: each noun's senses weighted by tagged frequency and by kind (artifacts first: the scenes hold objects),
// each sense with its hypernyms (decaying weights; nothing for the generic top of the hierarchy) and the words of
// its synset and definition. The head noun (the last one; "leg of the table" reads as "table leg") outweighs
// modifiers; WordNet collocations ("coffee_table", "sugar_bowl") and closed compounds ("door frame" ->
// "doorframe") are looked up first. Relation phrases (ending in a preposition, or a bare spatial word: "left",
// "behind", "cover") get no semantic part: among themselves they are exactly as the hash encoder places them.
// similarity() compares senses one pair at a time (the best pair; is-a by hypernym steps), which a single vector
// of a polysemous noun cannot: class matching uses it (class_match.h).
class WordNetTextEncoder : public TextEncoder {
 public:
  explicit WordNetTextEncoder(const std::string& dir = defaultDir(), WordNetEncoderOptions options = {});
  std::string id() const override;
  int dim() const override { return lexical_.dim() + options_.semanticDim; }
  std::vector<std::vector<float>> encode(const std::vector<std::string>& texts) override;
  float similarity(const std::string& a, const std::string& b) override;
  // The nouns a phrase was read as, head last ("leg of the table" -> table, leg), for tests and docs.
  std::vector<std::string> nouns(const std::string& text) const;
  // $SPLATREL_WORDNET_DIR, else /usr/share/wordnet (Debian's wordnet-base).
  static std::string defaultDir();

 private:
  struct Sense {
    uint32_t offset = 0;
    double weight = 0;                       // of the lemma's senses, summing to 1
    double relative = 0;                     // weight / the lemma's largest
    std::map<uint32_t, int> ancestors;       // hypernyms within hypernymSteps, by steps (itself at 0)
    std::map<std::string, double> features;  // unit length
  };
  const std::vector<Sense>& senses(const std::string& word) const;
  double nounSimilarity(const std::string& a, const std::string& b) const;
  std::vector<float> semantic(const std::vector<std::string>& nouns) const;
  std::shared_ptr<const WordNetNouns> wn_;
  WordNetEncoderOptions options_;
  mutable HashTextEncoder lexical_;
  mutable std::mutex mu_;
  mutable std::unordered_map<std::string, std::vector<Sense>> senseCache_;
};

}  // namespace splatrel
