#include "fields/graph/segmentation.h"

#include "fields/graph/teacher_evidence.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <unordered_map>

namespace splatrel {

namespace {
// Lower-case words; "what's" reads as "what is", and a word ending in "n't" stays whole (negation refuses it).
std::vector<std::string> words(const std::string& text) {
  std::vector<std::string> out;
  std::string w;
  auto flush = [&] {
    if (w.empty()) return;
    if (w.size() > 2 && w.compare(w.size() - 2, 2, "'s") == 0 && (w == "what's" || w == "that's" || w == "which's" || w == "it's"))
      out.push_back(w.substr(0, w.size() - 2)), out.push_back("is");
    else out.push_back(w);
    w.clear();
  };
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (std::isalnum(c) || c == '-' || c == '\'') w += char(std::tolower(c));
    else flush();
  }
  flush();
  return out;
}

std::string join(const std::vector<std::string>& w, size_t a, size_t b) {
  std::string s;
  for (size_t i = a; i < b && i < w.size(); ++i) s += (s.empty() ? "" : " ") + w[i];
  return s;
}

const std::map<std::string, std::vector<std::string>>& aliases() {
  static const std::map<std::string, std::vector<std::string>> a = {{"on", {"standing on", "lying on", "hanging on"}},
                                                                    {"on top of", {"standing on", "lying on"}},
                                                                    {"upon", {"standing on", "lying on", "hanging on"}},
                                                                    {"atop", {"standing on", "lying on"}},
                                                                    {"in", {"inside", "standing in"}},
                                                                    {"inside of", {"inside"}},
                                                                    {"within", {"inside"}},
                                                                    {"under", {"lower than"}},
                                                                    {"below", {"lower than"}},
                                                                    {"beneath", {"lower than"}},
                                                                    {"underneath", {"lower than"}},
                                                                    {"above", {"higher than"}},
                                                                    {"over", {"higher than"}},
                                                                    {"near", {"close by"}},
                                                                    {"next to", {"close by"}},
                                                                    {"close to", {"close by"}},
                                                                    {"beside", {"close by"}},
                                                                    {"by", {"close by"}}};
  return a;
}

const std::set<std::string> kArticles = {"the", "a", "an"};
const std::set<std::string> kAuxiliaries = {"is", "are", "was", "were", "does", "do", "did"};
const std::set<std::string> kRelatives = {"that", "which", "who", "whom"};
// Said before the query proper ("show me all the cups on the table").
const std::set<std::string> kLead = {"find", "show",  "me",   "please", "select", "segment", "highlight", "give", "get",
                                     "all",  "every", "each", "the",    "a",      "an",      "some",      "any"};
// Nouns that name no class: the side they stand on is open.
// ("object" and "item" are classes of 3DSSG's vocabulary: not here.)
const std::set<std::string> kOpenNouns = {"anything", "something", "everything", "thing", "things", "stuff", "one", "ones", "whatever"};
const std::set<std::string> kNegations = {"not", "no", "never", "without", "nothing", "none", "neither", "nor", "except"};
// Words a relation span never holds: they tell the nouns and clauses apart.
bool structural(const std::string& w) {
  return kArticles.count(w) || kAuxiliaries.count(w) || kRelatives.count(w) || w == "what" || w == "other";
}
// The words a relation phrase ends with ("standing on", "part of", "bigger than", "close by"): a span that ends
// otherwise is a noun however near a predicate it is ("the tv stand" is no "standing on").
bool endsRelation(const std::string& w) {
  static const std::set<std::string> words = {"on",     "in",         "of",    "to",    "than",    "as",   "by",     "at",   "inside",
                                              "under",  "over",       "above", "below", "beneath", "near", "beside", "upon", "atop",
                                              "within", "underneath", "onto",  "into",  "from",    "with", "against"};
  return words.count(w) > 0;
}

// Verbs said before a preposition ("standing next to", "sits on"): part of the relation's words. A list, not
// "-ing": "the painting above the sofa", "the ceiling above the floor".
bool verbBeforePreposition(const std::string& w) {
  static const std::set<std::string> verbs = {"stand",  "stands",  "standing", "sit",  "sits",  "sitting", "lie",   "lies",  "lying",
                                              "hang",   "hangs",   "hanging",  "rest", "rests", "resting", "lean",  "leans", "leaning",
                                              "placed", "located", "put",      "kept", "set",   "mounted", "stored"};
  return verbs.count(w) > 0;
}

std::string quoted(const std::string& text) { return "'" + text + "'"; }

std::string predicateList(const Vocabulary& predicates) {
  std::string known;
  for (const auto& p : predicates.names)
    if (p != "none") known += (known.empty() ? "" : ", ") + p;
  return known;
}
}  // namespace

namespace {
// Refuses what the parser does not understand: negations, several nouns or relations joined, directions.
void refuseUnderstoodNot(const std::string& text, const std::vector<std::string>& w, const Vocabulary& predicates) {
  for (const auto& x : w) {
    if (kNegations.count(x) || (x.size() > 3 && x.compare(x.size() - 3, 3, "n't") == 0))
      throw std::runtime_error(quoted(text) + ": negation ('" + x +
                               "') is not understood: a query names what is in a relation (\"the cup on the table\"), not what is not");
    if (x == "and" || x == "or")
      throw std::runtime_error(quoted(text) + ": '" + x +
                               "' joins several nouns or relations; one subject, one relation and one object per query are understood "
                               "(\"the cup on the table\")");
    if (x == "behind" || x == "front" || x == "left" || x == "right" || x == "opposite")
      throw std::runtime_error(quoted(text) + ": directions ('" + x + "') are not understood; the relations are " +
                               predicateList(predicates));
  }
}

// A span of the query's words read as a relation: its predicates and how well they match.
struct RelationSpan {
  size_t i, j;
  float score;
  std::vector<std::string> preds;
};

// Every span of up to four words from `first` that holds no structural word, scored against the predicates: an
// alias gives 1, else the best cosine of the span's embedding (one batch: an embedding service is asked once).
std::vector<RelationSpan> relationSpans(const std::vector<std::string>& w, size_t first, TextEncoder& enc, const Vocabulary& predicates) {
  const size_t n = w.size();
  std::vector<RelationSpan> spans;
  std::vector<std::string> texts;
  for (size_t i = first; i < n; ++i)
    for (size_t j = i + 1; j <= n && j <= i + 4 && !structural(w[j - 1]); ++j) {
      spans.push_back({i, j, -2.0f, {}});
      texts.push_back(join(w, i, j));
    }
  std::set<std::string> vocab(predicates.names.begin(), predicates.names.end());
  const std::vector<std::vector<float>> embedded = texts.empty() ? std::vector<std::vector<float>>{} : enc.encode(texts);
  for (size_t k = 0; k < spans.size(); ++k) {
    RelationSpan& s = spans[k];
    auto al = aliases().find(texts[k]);
    if (al != aliases().end())
      for (const auto& p : al->second)
        if (vocab.count(p)) s.preds.push_back(p), s.score = 1.0f;
    if (!s.preds.empty()) continue;
    const bool named = vocab.count(texts[k]) > 0;
    if (!named && !endsRelation(w[s.j - 1])) continue;
    for (size_t p = 0; p < predicates.names.size(); ++p) {
      if (predicates.names[p] == "none") continue;
      const float v = predicates.names[p] == texts[k] ? 1.0f : cosineSimilarity(embedded[k], predicates.embeddings[p]);
      if (v > s.score) s.score = v, s.preds.assign(1, predicates.names[p]);
    }
  }
  return spans;
}
}  // namespace

RelationQueryText parseRelationQuery(const std::string& text, TextEncoder& enc, const Vocabulary& predicates) {
  RelationQueryText q;
  q.text = text;
  const std::vector<std::string> w = words(text);
  const size_t n = w.size();
  if (w.empty()) throw std::runtime_error("the query text is empty");
  refuseUnderstoodNot(text, w, predicates);
  size_t first = 0;
  while (first < n && kLead.count(w[first])) ++first;
  bool question = false;
  if (first < n && (w[first] == "what" || w[first] == "which")) question = true, ++first;
  while (first < n && kArticles.count(w[first])) ++first;

  const std::vector<RelationSpan> spans = relationSpans(w, first, enc, predicates);
  const RelationSpan* best = nullptr;
  for (const auto& s : spans)  // the better match; on a tie the longer span ("on top of" over "on")
    if (!best || s.score > best->score + 1e-6f || (std::abs(s.score - best->score) <= 1e-6f && s.j - s.i > best->j - best->i)) best = &s;
  if (!best || best->score < 0.5f)
    throw std::runtime_error("cannot find a relation in " + quoted(text) +
                             ": expected SUBJECT RELATION OBJECT (\"the picture hanging on the wall\", \"what stands on the table\", \"the "
                             "table the lamp stands on\") with a relation like " +
                             predicateList(predicates));
  size_t bi = best->i;
  const size_t bj = best->j;
  q.predicates = best->preds;
  q.predicateScore = best->score;
  if (aliases().count(join(w, bi, bj)) && (bi > first + 1 || (bi > first && question)) && verbBeforePreposition(w[bi - 1])) {
    // The verb goes with the preposition; where together they match one of the alias's predicates ("stands on":
    // standing on) that one is meant. A verb right after the article is a noun: "the stand on the table".
    --bi;
    for (const auto& s : spans)
      if (s.i == bi && s.j == bj && s.score >= 0.5f && s.preds.size() == 1 &&
          std::find(q.predicates.begin(), q.predicates.end(), s.preds[0]) != q.predicates.end())
        q.predicates = s.preds, q.predicateScore = s.score;
  }
  q.predicateText = join(w, bi, bj);

  // A noun phrase: articles dropped, "other" noted; open nouns ("things") leave it empty. Throws where words that
  // separate nouns or clauses are left inside it.
  bool other = false, openNoun = false;
  auto nounPhrase = [&](size_t a, size_t b, bool partner) {
    while (a < b && (kArticles.count(w[a]) || w[a] == "other")) other = other || (partner && w[a] == "other"), ++a;
    std::vector<std::string> kept;
    for (size_t i = a; i < b; ++i) {
      if (structural(w[i]))
        throw std::runtime_error(
            quoted(text) + ": cannot tell the nouns apart in '" + join(w, a, b) + "' (the relation is '" + q.predicateText +
            "'); write one noun on each side: \"the saucer the cup stands on\", \"the lid that is part of the teapot\"");
      kept.push_back(w[i]);
    }
    const std::string np = join(kept, 0, kept.size());
    if (!kOpenNouns.count(np)) return np;
    openNoun = openNoun || partner;
    return std::string();
  };
  // A second relation in a noun ("the cup on the table next to the lamp") is refused, not read as a noun.
  auto refuseRelationIn = [&](size_t a, size_t b) {
    for (const auto& s : spans)
      if (s.i >= a && s.j <= b && s.score >= 0.5f)
        throw std::runtime_error(quoted(text) + ": several relations ('" + join(w, s.i, s.j) + "', '" + q.predicateText +
                                 "'); one relation per query is understood");
  };
  std::string answerNoun, partnerNoun;
  if (bj < n) {
    // Words after the relation: its object; the answer is the subject, before it ("the lid that is part of the
    // teapot", "what is on the table", "which cup is on the table").
    if (kRelatives.count(w[bj]) || w[bj] == "what")
      throw std::runtime_error(quoted(text) + ": '" + q.predicateText + " " + w[bj] +
                               "' clauses are not understood; write \"the saucer the cup stands on\" or \"what is the cup standing on\"");
    size_t e = bi;
    while (e > first && (kAuxiliaries.count(w[e - 1]) || kRelatives.count(w[e - 1]))) --e;
    refuseRelationIn(first, e);
    refuseRelationIn(bj, n);
    q.answer = QueryRole::Subject;
    answerNoun = nounPhrase(first, e, false);
    partnerNoun = nounPhrase(bj, n, true);
    if (partnerNoun.empty() && !other && !openNoun)
      throw std::runtime_error("no object after the relation '" + q.predicateText + "' in " + quoted(text));
  } else {
    // The relation ends the text: the answer is its object, named first ("the saucer [that] the cup is standing
    // on", "which table is the lamp on") or asked for ("what is the lamp standing on"); the subject follows the
    // first word that starts a clause (an article, "that", "is", ...).
    size_t e = bi;
    while (e > first && kAuxiliaries.count(w[e - 1])) --e;
    size_t split = first + (question ? 0 : 1);
    while (split < e && !structural(w[split])) ++split;
    if (split >= e)
      throw std::runtime_error(quoted(text) + " ends with the relation '" + q.predicateText +
                               "' without naming both sides: ask \"the cup standing on the table\", \"what is the cup standing on\" or "
                               "\"the table the cup is standing on\"");
    size_t s = split;
    while (s < e && (kAuxiliaries.count(w[s]) || kRelatives.count(w[s]))) ++s;
    refuseRelationIn(first, split);
    refuseRelationIn(s, e);
    q.answer = QueryRole::Object;
    answerNoun = nounPhrase(first, split, false);
    partnerNoun = nounPhrase(s, e, true);
    if (partnerNoun.empty() && !other && !openNoun)
      throw std::runtime_error("no subject before the relation '" + q.predicateText + "' in " + quoted(text));
  }
  if (other && partnerNoun.empty()) {
    // "the cup higher than the other one": the partner is of the answer's noun.
    if (answerNoun.empty()) throw std::runtime_error(quoted(text) + ": 'the other' needs a noun (\"the cup higher than the other cup\")");
    partnerNoun = answerNoun;
  }
  if (answerNoun.empty() && partnerNoun.empty())
    throw std::runtime_error(quoted(text) + " names no noun on either side of the relation '" + q.predicateText +
                             "' (\"what stands on the table\")");
  q.otherPartner = other;
  (q.answer == QueryRole::Subject ? q.subject : q.object) = answerNoun;
  (q.answer == QueryRole::Subject ? q.object : q.subject) = partnerNoun;
  return q;
}

namespace {
// The singulars a plural noun may stand for, of its last word (those that name a class count): cups -> cup;
// boxes -> box, boxe; bodies -> body; shelves -> shelf, shelfe, shelv, shelve.
std::vector<std::string> singularsOf(const std::string& noun) {
  const size_t sp = noun.rfind(' ');
  const std::string head = sp == std::string::npos ? noun : noun.substr(sp + 1),
                    lead = sp == std::string::npos ? "" : noun.substr(0, sp + 1);
  auto ends = [&](const char* s) {
    const size_t k = std::char_traits<char>::length(s);
    return head.size() > k + 1 && head.compare(head.size() - k, k, s) == 0;
  };
  std::vector<std::string> out;
  if (ends("ies")) out.push_back(head.substr(0, head.size() - 3) + "y");
  if (ends("ves")) out.push_back(head.substr(0, head.size() - 3) + "f"), out.push_back(head.substr(0, head.size() - 3) + "fe");
  if (ends("es")) out.push_back(head.substr(0, head.size() - 2));
  if (ends("s") && !ends("ss") && !ends("us") && !ends("is")) out.push_back(head.substr(0, head.size() - 1));
  for (auto& s : out) s = lead + s;
  return out;
}
}  // namespace

NounMatch matchQueryNoun(const std::string& noun, TextEncoder& enc, const std::vector<std::string>& classes) {
  NounMatch r;
  r.noun = normalizedNoun(noun);
  TextEncoder& matching = classMatchingEncoder(enc);
  std::optional<ClassMatch> m = matchClass(matching, r.noun, classes);
  const std::vector<std::string> singulars = singularsOf(r.noun);
  if (!m || !m->exact)
    for (const auto& s : singulars) {
      std::optional<ClassMatch> ms = matchClass(matching, s, classes);
      // A singular that names a class beats any near match; else the more similar near match.
      if (ms && (ms->exact || !m || ms->similarity > m->similarity + 1e-6f)) {
        m = ms, r.singular = s;
        if (ms->exact) break;
      }
    }
  if (!m) {
    std::string known;
    for (size_t c = 0; c < classes.size() && c < 40; ++c) known += (c ? ", " : "") + classes[c];
    throw std::runtime_error("no class like '" + r.noun + "' in the class vocabulary (" + known + (classes.size() > 40 ? ", ..." : "") +
                             ")");
  }
  r.match = *m;
  if (r.singular.empty()) {
    r.described = describeMatch(r.noun, r.match);
  } else {
    char b[32];
    std::snprintf(b, sizeof b, " %.2f", r.match.similarity);
    r.described = r.noun + " -> " + r.match.name + (r.match.exact ? "" : b);
  }
  return r;
}

namespace {
// Which pairs a query's predicates may score, and how: support and containment need contact (the subject, or one
// of its parts, touches the object: a cup on the shelf board does not stand on the table, whatever the head says;
// docs/graphs.md measures it); support also leaves out a subject's own parts and the object's (a table does not
// stand on its leg, nor a leg on its table).
struct PairRules {
  const PredictedGraph& graph;
  InstanceRelations& rel;
  const std::vector<std::string>& predicates;  // the query's
  const std::string& objectClass;              // the query's object class, empty when open
  const std::set<size_t> objectSet;            // the object side's instances
  const float threshold;
  bool needContact = false, support = false, havePartOf = false, partOf = false;
  float reach = 1e-6f;
  std::map<size_t, size_t> wholeCache;  // part -> its best whole (itself for none)
  std::map<size_t, std::vector<size_t>> partsCache;

  PairRules(const PredictedGraph& g, InstanceRelations& r, const RelationQueryText& q, const std::string& objClass,
            const std::vector<size_t>& objects, const Vocabulary& vocabulary, float thr, bool contactForSupport)
      : graph(g), rel(r), predicates(q.predicates), objectClass(objClass), objectSet(objects.begin(), objects.end()), threshold(thr) {
    static const std::set<std::string> contactPredicates = {"standing on", "lying on", "hanging on", "attached to",
                                                            "standing in", "inside",   "part of"};
    static const std::set<std::string> supportPredicates = {"standing on", "lying on", "hanging on", "standing in", "inside"};
    needContact = contactForSupport && !predicates.empty(), support = !predicates.empty();
    for (const auto& p : predicates)
      needContact = needContact && contactPredicates.count(p) > 0, support = support && supportPredicates.count(p) > 0;
    havePartOf = std::find(vocabulary.names.begin(), vocabulary.names.end(), std::string("part of")) != vocabulary.names.end();
    partOf = predicates == std::vector<std::string>{"part of"};
    reach = std::max(graph.clusterRadius, 1e-6f);
  }
  static bool boxesMeet(const GraphInstance& a, const GraphInstance& b, float d) {
    for (int k = 0; k < 3; ++k)
      if (a.boxMin[k] - d > b.boxMax[k] || b.boxMin[k] - d > a.boxMax[k]) return false;
    return true;
  }
  static float largestSide(const GraphInstance& a) {
    const glm::vec3 d = a.boxMax - a.boxMin;
    return std::max(d.x, std::max(d.y, d.z));
  }
  // The parts of an instance: those whose relevancy for "<instance> part of <it>" (it the query, in the object role)
  // passes the threshold, no larger than it (largest box sides), whose boxes come within half its largest side (at
  // least the radius) of its box, and of which it is the best-scored such whole: thin legs are mostly faint
  // Gaussians, left out of the clusters, so a leg's instance need not touch the top's; a leg near a lamp on the
  // table is the table's part, not the lamp's. Where the object is named, its instances are no part of anything
  // (the floor is no part of the table); where it is open, size keeps the rug a table stands on from being the
  // table's part. One level.
  float partScore(size_t whole, size_t part) {
    const GraphInstance &w = graph.instances[whole], &p = graph.instances[part];
    if (whole == part || (!objectClass.empty() && objectSet.count(part)) || largestSide(p) > largestSide(w) + reach) return -1.0f;
    if (!boxesMeet(w, p, std::max(reach, 0.5f * largestSide(w)))) return -1.0f;
    const float v = rel.relevancy(w.id, QueryRole::Object, "part of", p.id);
    return v > threshold ? v : -1.0f;
  }
  size_t wholeOf(size_t part) {
    auto it = wholeCache.find(part);
    if (it != wholeCache.end()) return it->second;
    size_t best = part;
    float bestScore = -1.0f;
    for (size_t w = 0; w < graph.instances.size(); ++w)
      if (const float v = partScore(w, part); v > bestScore) bestScore = v, best = w;
    return wholeCache[part] = best;
  }
  const std::vector<size_t>& partsOf(size_t k) {
    auto it = partsCache.find(k);
    if (it != partsCache.end()) return it->second;
    std::vector<size_t> parts;
    if (needContact && havePartOf)
      for (size_t o = 0; o < graph.instances.size(); ++o)
        if (partScore(k, o) > 0 && wholeOf(o) == k) parts.push_back(o);
    return partsCache[k] = std::move(parts);
  }
  bool isPartOf(size_t part, size_t whole) {
    const auto& p = partsOf(whole);
    return std::find(p.begin(), p.end(), part) != p.end();
  }
  // A part touches its whole or another of the whole's parts: a shelf board is held by the shelf's sides.
  bool contact(size_t s, size_t o) {
    if (rel.touching(graph.instances[s].id, graph.instances[o].id)) return true;
    for (size_t y : partsOf(s))
      if (y != o && rel.touching(graph.instances[y].id, graph.instances[o].id)) return true;
    if (partOf)
      for (size_t y : partsOf(o))
        if (y != s && rel.touching(graph.instances[s].id, graph.instances[y].id)) return true;
    return false;
  }
  // A pair's score: the head's best mean relevancy over the query's predicates, the subject as the query; -1
  // where the rules above leave the pair out.
  float pairScore(size_t s, size_t o) {
    if (s == o) return -1.0f;
    if (needContact && !contact(s, o)) return -1.0f;
    if (needContact && support && (isPartOf(o, s) || isPartOf(s, o))) return -1.0f;
    float best = -1.0f;
    for (const auto& p : predicates)
      best = std::max(best, rel.relevancy(graph.instances[s].id, QueryRole::Subject, p, graph.instances[o].id));
    return best;
  }
};
}  // namespace

SegmentResult answerRelationQuery(const PredictedGraph& graph, InstanceRelations& rel, TextEncoder& enc, const Vocabulary& classes,
                                  const Vocabulary& predicates, const std::string& text, const AnswerRule& rule) {
  const float threshold = rule.threshold;
  SegmentResult r;
  r.query = parseRelationQuery(text, enc, predicates);
  if (!r.query.object.empty()) {
    const NounMatch om = matchQueryNoun(r.query.object, enc, classes.names);
    r.objectClass = om.match.name, r.objectMatch = om.described;
  }
  if (!r.query.subject.empty()) {
    const NounMatch sm = matchQueryNoun(r.query.subject, enc, classes.names);
    r.subjectClass = sm.match.name, r.subjectMatch = sm.described;
  }
  // The two sides: a named side is the instances of its class; an open one every instance not of the other's.
  std::vector<size_t> subjects, objects;
  for (size_t k = 0; k < graph.instances.size(); ++k) {
    const std::string& label = graph.instances[k].label();
    if (r.subjectClass.empty() ? label != r.objectClass : label == r.subjectClass) subjects.push_back(k);
    if (r.objectClass.empty() ? label != r.subjectClass : label == r.objectClass) objects.push_back(k);
  }
  for (size_t o : objects) r.objectInstances.push_back(graph.instances[o].id);
  const bool answerIsSubject = r.query.answer == QueryRole::Subject;
  for (size_t k : answerIsSubject ? objects : subjects) r.partnerInstances.push_back(graph.instances[k].id);

  PairRules rules(graph, rel, r.query, r.objectClass, objects, predicates, threshold, rule.contactForSupport);
  const bool support = rules.support;
  auto pairScore = [&](size_t s, size_t o) { return rules.pairScore(s, o); };
  const std::vector<size_t>& candidates = answerIsSubject ? subjects : objects;
  const std::vector<size_t>& partners = answerIsSubject ? objects : subjects;
  // Asked what something stands on (the object role of support), each subject answers with its best-scored
  // candidate only: a lamp on a table is near the table's leg and the rug, a picture on a shelf board touches the
  // shelf's side, and the head scores them above the threshold (docs/graphs.md). The best among the candidates, not
  // among all instances: that measured worse (the lounge's teapot is scored highest on something else).
  std::map<size_t, size_t> supportOf;  // subject -> its best candidate
  if (!answerIsSubject && support)
    for (size_t p : partners) {
      float best = -1.0f;
      for (size_t c : candidates)
        if (const float v = pairScore(p, c); v > best) best = v, supportOf[p] = c;
    }
  for (size_t c : candidates) {
    const GraphInstance& inst = graph.instances[c];
    SegmentCandidate cand{inst.id, inst.label(), 0.0f, 0, false};
    for (size_t p : partners) {
      if (!supportOf.empty() && supportOf.count(p) && supportOf[p] != c) continue;
      const float v = answerIsSubject ? pairScore(c, p) : pairScore(p, c);
      if (v > cand.score) cand.score = v, cand.bestObject = graph.instances[p].id;
    }
    cand.kept = cand.bestObject != 0 && cand.score > threshold;
    r.candidates.push_back(cand);
  }
  std::stable_sort(r.candidates.begin(), r.candidates.end(), [](const auto& a, const auto& b) { return a.score > b.score; });
  for (const auto& c : r.candidates)
    if (c.kept) r.kept.push_back(c.instance);
  // Nothing passes: the query still names something that exists, so its best candidate answers above the floor;
  // but not where the pair's subject stands (hangs, lies...) on something else above the threshold: a thing rests
  // on one support (a shoe on the floor by the rug scores 0.35 "standing on" the rug and 0.86 on the floor).
  if (r.kept.empty() && !r.candidates.empty() && r.candidates[0].bestObject != 0 && r.candidates[0].score > rule.floor) {
    std::map<int, size_t> indexOf;
    for (size_t k = 0; k < graph.instances.size(); ++k) indexOf[graph.instances[k].id] = k;
    const size_t c = indexOf.at(r.candidates[0].instance), p = indexOf.at(r.candidates[0].bestObject);
    const size_t subject = answerIsSubject ? c : p, object = answerIsSubject ? p : c;
    bool elsewhere = false;
    if (support)
      for (size_t k = 0; k < graph.instances.size() && !elsewhere; ++k)
        elsewhere = k != subject && k != object && pairScore(subject, k) > threshold;
    if (!elsewhere) {
      r.candidates[0].kept = true, r.belowThreshold = true;
      r.kept.push_back(r.candidates[0].instance);
    }
  }
  return r;
}

namespace {
// The relationship head on the graph's clustered Gaussians: each (query, role, predicate) scores them all once,
// averaged per instance (opacity weights), as the graph's pairs are.
class FieldInstanceRelations : public InstanceRelations {
 public:
  FieldInstanceRelations(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model,
                         const std::vector<float>& latents, TextEncoder& enc, const Vocabulary& predicates, const GraphOptions& opt)
      : graph_(graph), dec_(dec), model_(model), latents_(latents), predicates_(predicates), opt_(opt), C_(model.featureChannels) {
    const auto& mean = model.group(ParamGroup::Means);
    const auto& logit = model.group(ParamGroup::OpacityLogits);
    start_.push_back(0);
    for (size_t k = 0; k < graph.instances.size(); ++k) {
      index_[graph.instances[k].id] = k;
      for (uint32_t i : graph.instances[k].gaussians) {
        feat_.insert(feat_.end(), latents.begin() + long(i * C_), latents.begin() + long((i + 1) * C_));
        pos_.insert(pos_.end(), {mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]});
        weight_.push_back(sigmoid(logit[i]));
      }
      start_.push_back(weight_.size());
    }
    negatives_ = enc.encode(opt.relevancy.relationNegatives);
  }

  float relevancy(int query, QueryRole role, const std::string& predicate, int other) override {
    const auto key = std::make_tuple(query, int(role), predicate);
    auto it = means_.find(key);
    if (it == means_.end()) {
      const GraphInstance& q = graph_.instances.at(index_.at(query));
      if (!queries_.count(query)) queries_.emplace(query, instanceQuery(q, model_, latents_));
      RelationScorer scorer(dec_, queries_.at(query), role, terms(predicate), opt_.relevancy.temperature);
      std::vector<float> rho(weight_.size());
      scorer.score(weight_.size(), feat_.data(), C_, pos_.data(), nullptr, rho.data());
      std::vector<float> means(graph_.instances.size());
      for (size_t o = 0; o < means.size(); ++o) {
        double num = 0, den = 0;
        for (size_t j = start_[o]; j < start_[o + 1]; ++j) num += double(weight_[j]) * rho[j], den += weight_[j];
        means[o] = den > 0 ? float(num / den) : 0.0f;
      }
      it = means_.emplace(key, std::move(means)).first;
    }
    return it->second[index_.at(other)];
  }

  bool touching(int a, int b) override {
    const std::pair<int, int> key(std::min(a, b), std::max(a, b));
    auto it = touched_.find(key);
    if (it != touched_.end()) return it->second;
    return touched_[key] = touchingOnce(graph_.instances.at(index_.at(a)), graph_.instances.at(index_.at(b)));
  }

 private:
  const RelationTerms& terms(const std::string& predicate) {
    auto it = terms_.find(predicate);
    if (it != terms_.end()) return it->second;
    const auto p = std::find(predicates_.names.begin(), predicates_.names.end(), predicate);
    if (p == predicates_.names.end()) throw std::runtime_error("the predicate '" + predicate + "' is not in the predicate vocabulary");
    return terms_
        .emplace(predicate, relationTerms(dec_, predicate, predicates_.embeddings[size_t(p - predicates_.names.begin())], negatives_,
                                          opt_.relevancy.mode))
        .first->second;
  }

  bool touchingOnce(const GraphInstance& a, const GraphInstance& b) const {
    const float reach = std::max(graph_.clusterRadius, 1e-6f);
    for (int d = 0; d < 3; ++d)
      if (a.boxMin[d] - reach > b.boxMax[d] || b.boxMin[d] - reach > a.boxMax[d]) return false;
    const auto& mean = model_.group(ParamGroup::Means);
    std::unordered_map<uint64_t, std::vector<uint32_t>> cells;
    auto key = [](const glm::ivec3& c) {
      return (uint64_t(uint32_t(c.x) & 0x1FFFFF) << 42) | (uint64_t(uint32_t(c.y) & 0x1FFFFF) << 21) | uint64_t(uint32_t(c.z) & 0x1FFFFF);
    };
    auto at = [&](uint32_t i) { return glm::vec3(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]); };
    for (uint32_t i : b.gaussians) cells[key(glm::ivec3(glm::floor(at(i) / reach)))].push_back(i);
    for (uint32_t i : a.gaussians) {
      const glm::vec3 x = at(i);
      const glm::ivec3 c(glm::floor(x / reach));
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            auto it = cells.find(key(c + glm::ivec3(dx, dy, dz)));
            if (it == cells.end()) continue;
            for (uint32_t j : it->second)
              if (glm::length(at(j) - x) <= reach) return true;
          }
    }
    return false;
  }

  const PredictedGraph& graph_;
  const FieldDecoders& dec_;
  const GaussianModel& model_;
  const std::vector<float>& latents_;
  const Vocabulary& predicates_;
  const GraphOptions& opt_;
  const size_t C_;
  std::vector<float> feat_, pos_, weight_;
  std::vector<size_t> start_;
  std::map<int, size_t> index_;
  std::vector<std::vector<float>> negatives_;
  std::map<std::string, RelationTerms> terms_;
  std::map<int, QueryPoint> queries_;
  std::map<std::tuple<int, int, std::string>, std::vector<float>> means_;
  std::map<std::pair<int, int>, bool> touched_;
};
}  // namespace

namespace {
// The field's relevancy fused with the training views' teacher answers, as the graph's kept edges are
// (edge_rules.h): (views answering p + k rho) / (views seeing both + k); 0 for a pair no view saw together. Two
// instances touch where some view saw them together: the views decide support, not a distance that shrinks with
// the Gaussians' spacing (docs/graphs.md measures both).
class FusedInstanceRelations : public InstanceRelations {
 public:
  FusedInstanceRelations(InstanceRelations& field, const TeacherEvidence& ev, const Vocabulary& predicates, float fieldViews)
      : field_(field), ev_(ev), k_(fieldViews) {
    for (size_t r = 0; r < ev.instanceIds.size(); ++r) row_[ev.instanceIds[r]] = r;
    for (size_t p = 0; p < predicates.names.size(); ++p) index_[predicates.names[p]] = p;
  }
  float relevancy(int query, QueryRole role, const std::string& predicate, int other) override {
    const int s = role == QueryRole::Subject ? query : other, o = role == QueryRole::Subject ? other : query;
    const PairEvidence* e = find(s, o);
    if (!e || e->views == 0) return 0.0f;  // the field is not asked for pairs no view saw
    auto p = index_.find(predicate);
    return fusedScore(e, p != index_.end() ? p->second : size_t(-1), field_.relevancy(query, role, predicate, other), k_);
  }
  bool touching(int a, int b) override {
    const PairEvidence *x = find(a, b), *y = find(b, a);
    return (x && x->views > 0) || (y && y->views > 0);
  }

 private:
  const PairEvidence* find(int s, int o) const {
    auto a = row_.find(s), b = row_.find(o);
    return a == row_.end() || b == row_.end() ? nullptr : ev_.find(a->second, b->second);
  }
  InstanceRelations& field_;
  const TeacherEvidence& ev_;
  const float k_;
  std::map<int, size_t> row_;
  std::map<std::string, size_t> index_;
};
}  // namespace

std::unique_ptr<InstanceRelations> fieldInstanceRelations(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model,
                                                          const std::vector<float>& latents, TextEncoder& enc, const Vocabulary& predicates,
                                                          const GraphOptions& opt) {
  return std::make_unique<FieldInstanceRelations>(graph, dec, model, latents, enc, predicates, opt);
}

SegmentResult segmentInstances(const PredictedGraph& graph, const FieldDecoders& dec, const GaussianModel& model,
                               const std::vector<float>& latents, TextEncoder& enc, const Vocabulary& classes, const Vocabulary& predicates,
                               const std::string& text, const GraphOptions& opt, InstanceRelations* field) {
  if (latents.size() != model.count * model.featureChannels)
    throw std::invalid_argument("segmentInstances: latents of another size than the model's features");
  std::unique_ptr<InstanceRelations> own;
  if (!field) own = fieldInstanceRelations(graph, dec, model, latents, enc, predicates, opt);
  InstanceRelations& relations = field ? *field : *own;
  const AnswerRule rule{opt.edgeThreshold, opt.answerFloor, opt.contactForSupport};
  if (opt.evidence) {
    FusedInstanceRelations fused(relations, *opt.evidence, predicates, opt.fieldViews);
    return answerRelationQuery(graph, fused, enc, classes, predicates, text, rule);
  }
  return answerRelationQuery(graph, relations, enc, classes, predicates, text, rule);
}

SegmentResult segmentByRelation(const FieldDecoders& dec, const GaussianModel& model, TextEncoder& enc, const Vocabulary& classes,
                                const Vocabulary& predicates, const std::string& text, GraphOptions opt,
                                const std::vector<float>* latents) {
  parseRelationQuery(text, enc, predicates);
  opt.pairFilter = [](const GraphInstance&, const GraphInstance&) { return false; };  // instances only
  PredictedGraph g = buildSceneGraph(dec, model, enc, classes, predicates, opt, latents);
  SegmentResult r =
      segmentInstances(g, dec, model, latents ? *latents : model.group(ParamGroup::Features), enc, classes, predicates, text, opt);
  r.graph = std::move(g);
  return r;
}

}  // namespace splatrel
