#pragma once
// The relationship store `supervise` writes: per image the downscaled mark map, per mark pair an embedded predicate
// set, the class names.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "fields/supervision/mask_io.h"
#include "fields/supervision/text_encoder.h"

namespace splatrel {

// Which end of a relationship the query (the clicked point) is: "what is <click> standing on?" puts the query
// as subject and the rendered pixels as objects; `Object` swaps them ("what is standing on <click>?").
enum class QueryRole { Subject, Object };

// One related pair of an image: subject and object marks and the predicates the teacher gave.
struct MarkRelation {
  int subject = 0, object = 0;
  std::vector<std::string> predicates;
};

// One image of the store: a reduced segmentation map and the dictionary of its related mask pairs.
struct StoreImage {
  int fullWidth = 0, fullHeight = 0, factor = 4, width = 0, height = 0;
  std::vector<uint8_t> seg;         // width x height: mark of the block centre's smallest mask, 0 = none
  std::vector<uint16_t> pairKeys;   // subject << 8 | object, sorted
  std::vector<uint32_t> pairIds;    // embedding id of each key
  std::vector<uint32_t> maskArea;   // reduced pixels per mark (index = mark, 256 entries)
  std::vector<uint32_t> markClass;  // class id of each mark from the teacher's `objects` answer (256 entries, kUnlabeled: none)
  // Mark under a full-resolution pixel.
  int markAt(int x, int y) const { return seg[size_t(y / factor) * width + size_t(x / factor)]; }
};

// The paper's compact relationship supervision: per image a segmentation map at 1/factor resolution and a
// dictionary (subject mark, object mark) -> embedding id into one deduplicated FP16 table. Id 0 is "none".
class RelationshipStore {
 public:
  static constexpr uint32_t kNone = 0;                 // embedding id of unrelated pairs
  static constexpr uint32_t kUnlabeled = 0xFFFFFFFFu;  // a pixel outside every mask: no supervision

  // Embedding id for a (ray pixel, query pixel) pair of an image, full-resolution coordinates.
  uint32_t lookup(size_t image, int rayX, int rayY, int queryX, int queryY, QueryRole role) const;
  // Embedding id for a (subject mark, object mark) pair of an image (kNone when unrelated or the same mark).
  uint32_t pairId(size_t image, int subjectMark, int objectMark) const;
  // Row `id` of the table as float (FP16 in memory).
  std::vector<float> embedding(uint32_t id) const;
  // The predicate set behind an id ("none" for 0), predicates joined by ", ".
  const std::string& phrase(uint32_t id) const { return phrases_.at(id); }

  // The class names of the teacher's `objects` answers, deduplicated, with their embeddings (same encoder).
  size_t classes() const { return classPhrases_.size(); }
  const std::string& className(uint32_t id) const { return classPhrases_.at(id); }
  std::vector<float> classEmbedding(uint32_t id) const;
  // Class id of a mark of an image (kUnlabeled when the teacher named none).
  uint32_t markClass(size_t image, int mark) const {
    const StoreImage& im = images_.at(image);
    return mark > 0 && mark < 256 ? im.markClass[size_t(mark)] : kUnlabeled;
  }

  size_t images() const { return images_.size(); }
  const StoreImage& image(size_t i) const { return images_.at(i); }
  size_t embeddings() const { return phrases_.size(); }
  int dim() const { return dim_; }
  const std::string& encoderId() const { return encoderId_; }
  // Bytes of the store as saved (segmentation maps, dictionaries, table, phrases).
  size_t bytes() const;

  // Binary file (docs/formats.md), written atomically; load checks the layout and names the file on errors.
  void save(const std::string& path) const;
  static RelationshipStore load(const std::string& path);

 private:
  friend class RelationshipStoreBuilder;
  std::vector<StoreImage> images_;
  std::vector<uint16_t> table_;  // embeddings() x dim FP16
  std::vector<std::string> phrases_;
  std::vector<uint16_t> classTable_;  // classes() x dim FP16
  std::vector<std::string> classPhrases_;
  int dim_ = 0;
  std::string encoderId_;
};

// Builds a store: add images (masks + the teacher's relations), then finish() embeds every distinct predicate
// once, averages multi-predicate pairs (mean of unit vectors, renormalized) and deduplicates predicate sets.
class RelationshipStoreBuilder {
 public:
  explicit RelationshipStoreBuilder(TextEncoder& encoder, int factor = 4);
  // Masks may overlap (smaller ones win); relations name marks of `masks`, others are ignored and counted.
  // `objects`: the teacher's class name per mark (marks not among the masks are ignored).
  void addImage(int width, int height, std::vector<MaskRegion> masks, const std::vector<MarkRelation>& relations,
                const std::map<int, std::string>& objects = {});
  // Same, from a 16-bit mark map (0 = no mask).
  void addImage(int width, int height, const std::vector<uint16_t>& markMap, const std::vector<MarkRelation>& relations,
                const std::map<int, std::string>& objects = {});
  RelationshipStore finish();
  size_t ignoredRelations() const { return ignored_; }

 private:
  TextEncoder& encoder_;
  int factor_;
  RelationshipStore store_;
  std::vector<std::vector<std::pair<uint16_t, std::string>>> pending_;  // per image: key -> predicate-set phrase
  std::vector<std::map<int, std::string>> pendingClasses_;              // per image: mark -> class name
  size_t ignored_ = 0;
};

// Canonical phrase of a predicate set: unique, sorted, joined by ", " (the dedup key of the table).
std::string predicateSetPhrase(const std::vector<std::string>& predicates);
// The predicates of a canonical phrase (split on ", ").
std::vector<std::string> phrasePredicates(const std::string& phrase);

}  // namespace splatrel
