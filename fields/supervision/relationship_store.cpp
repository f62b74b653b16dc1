#include "fields/supervision/relationship_store.h"

#include <glm/gtc/packing.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>
#include <stdexcept>

#include "engine/io/byte_io.h"
#include "engine/io/image_io.h"

namespace splatrel {

std::string predicateSetPhrase(const std::vector<std::string>& predicates) {
  std::set<std::string> s(predicates.begin(), predicates.end());
  s.erase("");
  std::string out;
  for (const auto& p : s) out += (out.empty() ? "" : ", ") + p;
  return out.empty() ? "none" : out;
}

namespace {
const char kMagic[] = "splatrel-relstore 2\n";
const char kMagicV1[] = "splatrel-relstore 1\n";  // before the class names: still read
}  // namespace

std::vector<std::string> phrasePredicates(const std::string& phrase) {
  std::vector<std::string> out;
  size_t a = 0;
  while (a <= phrase.size()) {
    size_t b = phrase.find(", ", a);
    if (b == std::string::npos) b = phrase.size();
    out.push_back(phrase.substr(a, b - a));
    a = b + 2;
  }
  return out;
}

uint32_t RelationshipStore::pairId(size_t image, int subjectMark, int objectMark) const {
  const StoreImage& im = images_.at(image);
  if (subjectMark <= 0 || objectMark <= 0 || subjectMark == objectMark) return kNone;
  uint16_t key = uint16_t((subjectMark << 8) | objectMark);
  auto it = std::lower_bound(im.pairKeys.begin(), im.pairKeys.end(), key);
  return it != im.pairKeys.end() && *it == key ? im.pairIds[size_t(it - im.pairKeys.begin())] : kNone;
}

uint32_t RelationshipStore::lookup(size_t image, int rayX, int rayY, int queryX, int queryY, QueryRole role) const {
  const StoreImage& im = images_.at(image);
  int r = im.markAt(rayX, rayY), q = im.markAt(queryX, queryY);
  if (r == 0 || q == 0) return kUnlabeled;
  return role == QueryRole::Subject ? pairId(image, q, r) : pairId(image, r, q);
}

std::vector<float> RelationshipStore::classEmbedding(uint32_t id) const {
  if (id >= classPhrases_.size()) throw std::out_of_range("relationship store: class id out of range");
  std::vector<float> v(static_cast<size_t>(dim_));
  for (int k = 0; k < dim_; ++k) v[k] = glm::unpackHalf1x16(classTable_[size_t(id) * dim_ + k]);
  return v;
}

std::vector<float> RelationshipStore::embedding(uint32_t id) const {
  std::vector<float> v(static_cast<size_t>(dim_));
  for (int k = 0; k < dim_; ++k) v[k] = glm::unpackHalf1x16(table_.at(size_t(id) * dim_ + k));
  return v;
}

size_t RelationshipStore::bytes() const {
  size_t b = sizeof kMagic - 1 + 4 + encoderId_.size() + 12 + table_.size() * 2;
  for (const auto& p : phrases_) b += 4 + p.size();
  for (const auto& im : images_) b += 6 * 4 + im.seg.size() + im.pairKeys.size() * 6;
  b += 4 + classTable_.size() * 2;
  for (const auto& p : classPhrases_) b += 4 + p.size();
  for (const auto& im : images_)
    b += 4 + 8 * size_t(std::count_if(im.markClass.begin(), im.markClass.end(), [](uint32_t c) { return c != kUnlabeled; }));
  return b;
}

namespace {
template <class T>
void put(std::string& o, T v) {
  o.append(reinterpret_cast<const char*>(&v), sizeof v);
}
void putStr(std::string& o, const std::string& s) {
  put<uint32_t>(o, uint32_t(s.size()));
  o += s;
}
}  // namespace

void RelationshipStore::save(const std::string& path) const {
  std::string o = kMagic;
  putStr(o, encoderId_);
  put<uint32_t>(o, uint32_t(dim_));
  put<uint32_t>(o, uint32_t(phrases_.size()));
  put<uint32_t>(o, uint32_t(images_.size()));
  o.append(reinterpret_cast<const char*>(table_.data()), table_.size() * 2);
  for (const auto& p : phrases_) putStr(o, p);
  for (const auto& im : images_) {
    for (int v : {im.fullWidth, im.fullHeight, im.factor, im.width, im.height}) put<uint32_t>(o, uint32_t(v));
    put<uint32_t>(o, uint32_t(im.pairKeys.size()));
    o.append(reinterpret_cast<const char*>(im.seg.data()), im.seg.size());
    o.append(reinterpret_cast<const char*>(im.pairKeys.data()), im.pairKeys.size() * 2);
    o.append(reinterpret_cast<const char*>(im.pairIds.data()), im.pairIds.size() * 4);
  }
  // Version 2: the class names, their FP16 table, and per image the (mark, class) pairs.
  put<uint32_t>(o, uint32_t(classPhrases_.size()));
  o.append(reinterpret_cast<const char*>(classTable_.data()), classTable_.size() * 2);
  for (const auto& p : classPhrases_) putStr(o, p);
  for (const auto& im : images_) {
    uint32_t n = 0;
    for (uint32_t c : im.markClass) n += c != kUnlabeled;
    put<uint32_t>(o, n);
    for (uint32_t m = 0; m < 256; ++m)
      if (im.markClass[m] != kUnlabeled) put<uint32_t>(o, m), put<uint32_t>(o, im.markClass[m]);
  }
  writeFileAtomic(path, o);
}

RelationshipStore RelationshipStore::load(const std::string& path) {
  const std::string b = readFileBytes(path);
  const bool v1 = b.compare(0, sizeof kMagicV1 - 1, kMagicV1) == 0;
  if (!v1 && b.compare(0, sizeof kMagic - 1, kMagic) != 0) throw std::runtime_error(path + ": not a splatrel relationship store");
  ByteReader in(b, path + ": relationship store", sizeof kMagic - 1);
  auto u32 = [&](const char* what) { return in.scalar<uint32_t>(what); };
  auto str = [&](const char* what) { return in.bytes(in.scalar<uint32_t>(what), what); };
  RelationshipStore s;
  s.encoderId_ = str("encoder");
  s.dim_ = int(u32("dim"));
  uint32_t ne = u32("embeddings"), ni = u32("images");
  if (s.dim_ <= 0 || s.dim_ > 65536 || ne == 0) throw std::runtime_error(path + ": bad header (dim or embedding count)");
  s.table_ = in.array<uint16_t>(uint64_t(ne) * uint64_t(s.dim_), "the embedding table");
  for (uint32_t i = 0; i < ne; ++i) s.phrases_.push_back(str("phrases"));
  for (uint32_t i = 0; i < ni; ++i) {
    StoreImage im;
    im.fullWidth = int(u32("image")), im.fullHeight = int(u32("image")), im.factor = int(u32("image"));
    im.width = int(u32("image")), im.height = int(u32("image"));
    uint32_t np = u32("image");
    if (im.fullWidth < 1 || im.fullWidth > 65535 || im.fullHeight < 1 || im.fullHeight > 65535 || im.factor < 1 || im.factor > 256)
      throw std::runtime_error(path + ": image " + std::to_string(i) + ": sizes out of range");
    if (np > 65536) throw std::runtime_error(path + ": image " + std::to_string(i) + ": too many pairs");
    if (im.factor <= 0 || im.width != (im.fullWidth + im.factor - 1) / im.factor ||
        im.height != (im.fullHeight + im.factor - 1) / im.factor)
      throw std::runtime_error(path + ": image " + std::to_string(i) + ": inconsistent sizes");
    im.seg = in.array<uint8_t>(uint64_t(im.width) * uint64_t(im.height), "image data");
    im.pairKeys = in.array<uint16_t>(np, "image data");
    im.pairIds = in.array<uint32_t>(np, "image data");
    for (size_t k = 1; k < im.pairKeys.size(); ++k)
      if (im.pairKeys[k] <= im.pairKeys[k - 1]) throw std::runtime_error(path + ": image " + std::to_string(i) + ": pair keys not sorted");
    for (uint32_t id : im.pairIds)
      if (id >= ne) throw std::runtime_error(path + ": image " + std::to_string(i) + ": embedding id out of range");
    im.maskArea.assign(256, 0);
    for (uint8_t m : im.seg) im.maskArea[m]++;
    im.markClass.assign(256, kUnlabeled);
    s.images_.push_back(std::move(im));
  }
  if (v1) return s;
  uint32_t nc = u32("classes");
  if (nc > (1u << 20)) throw std::runtime_error(path + ": bad class count");
  s.classTable_ = in.array<uint16_t>(uint64_t(nc) * uint64_t(s.dim_), "the class table");
  for (uint32_t i = 0; i < nc; ++i) s.classPhrases_.push_back(str("class names"));
  for (uint32_t i = 0; i < ni; ++i) {
    uint32_t n = u32("mark classes");
    if (n > 256) throw std::runtime_error(path + ": image " + std::to_string(i) + ": bad mark class count");
    for (uint32_t k = 0; k < n; ++k) {
      uint32_t m = u32("mark classes"), c = u32("mark classes");
      if (m == 0 || m > 255 || c >= nc) throw std::runtime_error(path + ": image " + std::to_string(i) + ": mark class out of range");
      s.images_[i].markClass[m] = c;
    }
  }
  in.finish("the class names");
  return s;
}

RelationshipStoreBuilder::RelationshipStoreBuilder(TextEncoder& encoder, int factor) : encoder_(encoder), factor_(factor) {
  if (factor < 1) throw std::runtime_error("relationship store: the reduction factor must be at least 1");
}

void RelationshipStoreBuilder::addImage(int width, int height, std::vector<MaskRegion> masks, const std::vector<MarkRelation>& relations,
                                        const std::map<int, std::string>& objects) {
  StoreImage im;
  im.fullWidth = width, im.fullHeight = height, im.factor = factor_;
  im.width = (width + factor_ - 1) / factor_, im.height = (height + factor_ - 1) / factor_;
  im.seg.assign(size_t(im.width) * im.height, 0);
  std::set<int> marks;
  for (auto& m : masks) {
    if (m.mark < 1 || m.mark > 255) throw std::runtime_error("relationship store: mark " + std::to_string(m.mark) + " outside 1..255");
    if (m.pixels.size() != size_t(width) * height) throw std::runtime_error("relationship store: mask size differs from the image");
    m.area = size_t(std::count_if(m.pixels.begin(), m.pixels.end(), [](uint8_t v) { return v != 0; }));
    marks.insert(m.mark);
  }
  // Larger first, so smaller masks are drawn over them; equal areas by mark for determinism.
  std::stable_sort(masks.begin(), masks.end(),
                   [](const MaskRegion& a, const MaskRegion& b) { return a.area != b.area ? a.area > b.area : a.mark < b.mark; });
  for (const auto& m : masks)
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) {
        int cx = std::min(width - 1, x * factor_ + factor_ / 2), cy = std::min(height - 1, y * factor_ + factor_ / 2);
        if (m.pixels[size_t(cy) * width + cx]) im.seg[size_t(y) * im.width + x] = uint8_t(m.mark);
      }
  im.maskArea.assign(256, 0);
  for (uint8_t m : im.seg) im.maskArea[m]++;
  std::map<uint16_t, std::vector<std::string>> pairs;
  for (const auto& r : relations) {
    if (!marks.count(r.subject) || !marks.count(r.object) || r.subject == r.object || r.predicates.empty()) {
      ++ignored_;
      continue;
    }
    auto& dst = pairs[uint16_t((r.subject << 8) | r.object)];
    dst.insert(dst.end(), r.predicates.begin(), r.predicates.end());
  }
  std::vector<std::pair<uint16_t, std::string>> pend;
  for (const auto& [k, preds] : pairs) pend.push_back({k, predicateSetPhrase(preds)});
  pending_.push_back(std::move(pend));
  std::map<int, std::string> cls;
  for (const auto& [mark, name] : objects)
    if (marks.count(mark) && !name.empty()) cls[mark] = name;
  pendingClasses_.push_back(std::move(cls));
  store_.images_.push_back(std::move(im));
}

void RelationshipStoreBuilder::addImage(int width, int height, const std::vector<uint16_t>& markMap,
                                        const std::vector<MarkRelation>& relations, const std::map<int, std::string>& objects) {
  if (markMap.size() != size_t(width) * height) throw std::runtime_error("relationship store: mark map size differs from the image");
  std::map<int, MaskRegion> byMark;
  for (size_t p = 0; p < markMap.size(); ++p) {
    int m = markMap[p];
    if (m == 0) continue;
    MaskRegion& r = byMark[m];
    if (r.pixels.empty()) r.mark = m, r.pixels.assign(markMap.size(), 0);
    r.pixels[p] = 1;
  }
  std::vector<MaskRegion> masks;
  for (auto& [m, r] : byMark) masks.push_back(std::move(r));
  addImage(width, height, std::move(masks), relations, objects);
}

RelationshipStore RelationshipStoreBuilder::finish() {
  // Every distinct predicate, embedded once; every distinct predicate set, one row.
  std::set<std::string> predicates{"none"};
  std::map<std::string, uint32_t> setIds{{"none", 0}};
  std::vector<std::string> sets{"none"};
  for (const auto& img : pending_)
    for (const auto& [k, phrase] : img) {
      if (setIds.emplace(phrase, uint32_t(sets.size())).second) sets.push_back(phrase);
      for (const auto& p : phrasePredicates(phrase)) predicates.insert(p);
    }
  std::vector<std::string> plist(predicates.begin(), predicates.end());
  auto vecs = encoder_.encode(plist);
  std::map<std::string, const std::vector<float>*> vecOf;
  for (size_t i = 0; i < plist.size(); ++i) vecOf[plist[i]] = &vecs[i];
  store_.dim_ = encoder_.dim();
  store_.encoderId_ = encoder_.id();
  store_.phrases_ = sets;
  store_.table_.assign(sets.size() * size_t(store_.dim_), 0);
  for (size_t s = 0; s < sets.size(); ++s) {
    std::vector<double> mean(size_t(store_.dim_), 0.0);
    for (const auto& p : phrasePredicates(sets[s])) {
      const auto& v = *vecOf.at(p);
      for (int k = 0; k < store_.dim_; ++k) mean[k] += v[k];
    }
    double n = 0;
    for (double x : mean) n += x * x;
    n = n > 0 ? 1.0 / std::sqrt(n) : 0.0;
    for (int k = 0; k < store_.dim_; ++k) store_.table_[s * store_.dim_ + k] = uint16_t(glm::packHalf1x16(float(mean[k] * n)));
  }
  for (size_t i = 0; i < pending_.size(); ++i) {
    StoreImage& im = store_.images_[i];
    for (const auto& [k, phrase] : pending_[i]) {
      im.pairKeys.push_back(k);
      im.pairIds.push_back(setIds.at(phrase));
    }
  }
  pending_.clear();
  // Class names: each distinct one embedded once.
  std::map<std::string, uint32_t> classIds;
  for (const auto& img : pendingClasses_)
    for (const auto& [m, name] : img) classIds.emplace(name, 0);
  std::vector<std::string> names;
  for (auto& [name, id] : classIds) id = uint32_t(names.size()), names.push_back(name);
  store_.classPhrases_ = names;
  store_.classTable_.assign(names.size() * size_t(store_.dim_), 0);
  if (!names.empty()) {
    auto cv = encoder_.encode(names);
    for (size_t c = 0; c < names.size(); ++c)
      for (int k = 0; k < store_.dim_; ++k) store_.classTable_[c * store_.dim_ + k] = uint16_t(glm::packHalf1x16(cv[c][size_t(k)]));
  }
  for (size_t i = 0; i < pendingClasses_.size(); ++i) {
    StoreImage& im = store_.images_[i];
    im.markClass.assign(256, RelationshipStore::kUnlabeled);
    for (const auto& [m, name] : pendingClasses_[i]) im.markClass[size_t(m)] = classIds.at(name);
  }
  pendingClasses_.clear();
  RelationshipStore out = std::move(store_);
  store_ = RelationshipStore();
  return out;
}

}  // namespace splatrel
