#pragma once
// Princeton WordNet 3.0's nouns (Debian's wordnet-base, read at run time): what the `wordnet` text encoder
// (wordnet_encoder.h) relates phrases with.
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace splatrel {

// The noun part of a WordNet database: lemmas -> synsets (most frequent sense first), each synset's lexicographer
// file and hypernyms, the tagged sense counts and the irregular plurals.
class WordNetNouns {
 public:
  // Reads DIR/index.noun, data.noun, noun.exc and cntlist.rev (cntlist.rev optional); a missing or malformed file
  // is an error naming it.
  explicit WordNetNouns(const std::string& dir);
  // One database per folder for the process (it takes ~0.3 s to read).
  static std::shared_ptr<const WordNetNouns> shared(const std::string& dir);

  struct Synset {
    uint8_t lexFile = 0;              // 6 = noun.artifact, 13 = noun.food, ... (WordNet's lexnames)
    uint8_t depth = 0;                // shortest hypernym path to a root (entity = 0)
    std::vector<uint32_t> hypernyms;  // @ and @i pointers (offsets into data.noun)
    std::vector<std::string> words;   // the synset's lemmas, lower case ("sofa", "couch", "lounge")
    std::string gloss;                // the definition, without the examples
  };
  // The lemma for a word or collocation ("table_legs" -> "table_leg"), by WordNet's morphy rules for nouns;
  // empty when WordNet has no such noun.
  std::string lemma(const std::string& word) const;
  // The lemma's synsets, most frequent first ({} when none).
  const std::vector<uint32_t>& senses(const std::string& lemma) const;
  // Tagged-corpus count of the lemma's sense (1-based), 0 when untagged.
  int senseCount(const std::string& lemma, size_t sense) const;
  const Synset* synset(uint32_t offset) const;
  const std::string& version() const { return version_; }  // "3.0", from data.noun's license header

 private:
  std::unordered_map<std::string, std::vector<uint32_t>> index_;
  std::unordered_map<std::string, std::vector<int>> counts_;
  std::unordered_map<std::string, std::string> exceptions_;
  std::unordered_map<uint32_t, Synset> synsets_;
  std::string version_;
};

}  // namespace splatrel
