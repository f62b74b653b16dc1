#include "fields/graph/teacher_evidence.h"

#include <algorithm>
#include <set>
#include <stdexcept>
#include <unordered_map>

#include "fields/graph/scene_graph_builder.h"
#include "fields/supervision/supervision_layout.h"

namespace splatrel {

namespace {
// Index of the nearest vocabulary entry by cosine (unit embeddings), -1 below `floor`.
int nearest(const std::vector<float>& e, const std::vector<std::vector<float>>& vocab, float floor) {
  int best = -1;
  float bestDot = floor;
  for (size_t k = 0; k < vocab.size(); ++k) {
    float d = 0;
    for (size_t j = 0; j < e.size() && j < vocab[k].size(); ++j) d += e[j] * vocab[k][j];
    if (d >= bestDot) bestDot = d, best = int(k);
  }
  return best;
}
}  // namespace

float fusedScore(const PairEvidence* e, size_t predicate, float rho, float k) {
  if (!e || e->views == 0) return 0.0f;
  const float answered = predicate < e->answered.size() ? float(e->answered[predicate]) : 0.0f;
  k = std::max(0.0f, k);
  return (answered + k * rho) / (float(e->views) + k);
}

TeacherEvidence liftTeacherAnswers(const MaskObservations& obs, const std::vector<int>& gaussianInstance,
                                   const std::vector<int>& instanceIds, const RelationshipStore& store, const std::string& dataDir,
                                   TextEncoder& encoder, const Vocabulary& classes, const std::vector<std::string>& predicates,
                                   int minVotes) {
  if (gaussianInstance.size() != obs.gaussians)
    throw std::invalid_argument("liftTeacherAnswers: the instances are of another model than the observations");
  if (obs.markOf.size() != obs.maskOf.size() || obs.stems.size() != obs.maskOf.size())
    throw std::invalid_argument("liftTeacherAnswers: observations without their marks");
  TeacherEvidence ev;
  ev.instanceIds = instanceIds;
  const size_t K = instanceIds.size(), P = predicates.size();
  std::unordered_map<int, size_t> row;
  for (size_t k = 0; k < K; ++k) row[instanceIds[k]] = k;
  ev.classVotes.assign(K, std::vector<double>(classes.names.size(), 0.0));
  // The store's class names and predicate phrases -> vocabulary entries, each once.
  std::vector<int> classOf(store.classes(), -1);
  for (uint32_t c = 0; c < store.classes(); ++c) classOf[c] = nearest(store.classEmbedding(c), classes.embeddings, -2.0f);
  std::vector<std::vector<int>> predicatesOf(store.embeddings());
  {
    std::set<std::string> phrases;
    for (uint32_t id = 1; id < store.embeddings(); ++id)
      for (const auto& p : phrasePredicates(store.phrase(id))) phrases.insert(p);
    const std::vector<std::string> list(phrases.begin(), phrases.end());
    std::vector<std::string> vocab;
    for (const auto& p : predicates) vocab.push_back(p);
    const auto pe = encoder.encode(list), ve = encoder.encode(vocab);
    std::map<std::string, int> to;
    for (size_t i = 0; i < list.size(); ++i) {
      auto exact = std::find(predicates.begin(), predicates.end(), list[i]);
      to[list[i]] = exact != predicates.end() ? int(exact - predicates.begin()) : nearest(pe[i], ve, 0.5f);
    }
    for (uint32_t id = 1; id < store.embeddings(); ++id) {
      std::set<int> s;
      for (const auto& p : phrasePredicates(store.phrase(id)))
        if (to[p] >= 0 && predicates[size_t(to[p])] != "none") s.insert(to[p]);
      predicatesOf[id].assign(s.begin(), s.end());
    }
  }
  std::map<std::string, size_t> imageOf;  // frame stem -> store image
  {
    const auto frames = supervisionFrames(dataDir);
    for (size_t i = 0; i < frames.size() && i < store.images(); ++i) imageOf[frames[i].stem] = i;
  }
  for (size_t v = 0; v < obs.maskOf.size(); ++v) {
    auto it = imageOf.find(obs.stems[v]);
    if (it == imageOf.end()) continue;
    const size_t img = it->second;
    ++ev.views;
    const int M = obs.masks[v];
    // votes[(local mask, row)]
    std::map<std::pair<int, size_t>, int> votes;
    const auto& of = obs.maskOf[v];
    for (size_t i = 0; i < of.size(); ++i) {
      if (of[i] <= 0 || !gaussianInstance[i]) continue;
      auto r = row.find(gaussianInstance[i]);
      if (r != row.end()) votes[{of[i], r->second}]++;
    }
    std::map<int, std::pair<size_t, int>> instOf;  // original mark -> (row, votes)
    for (const auto& [key, n] : votes) {
      if (key.first > M) continue;
      const int mark = obs.markOf[v][size_t(key.first - 1)];
      auto& cur = instOf[mark];
      if (n >= minVotes && n > cur.second) cur = {key.second, n};
    }
    for (auto i = instOf.begin(); i != instOf.end();) i = i->second.second ? std::next(i) : instOf.erase(i);
    for (const auto& [mark, in] : instOf) {
      const uint32_t cls = store.markClass(img, mark);
      if (cls != RelationshipStore::kUnlabeled && cls < classOf.size() && classOf[cls] >= 0)
        ev.classVotes[in.first][size_t(classOf[cls])] += 1.0;
    }
    // The marks the view's answer relates to anything: a view speaks of a pair only where it judged both (an LLM
    // leaves out what it sees too little of, as the simulated teacher does below 30% visibility).
    std::set<int> judged;
    for (uint16_t key : store.image(img).pairKeys) judged.insert(key >> 8), judged.insert(key & 0xFF);
    for (const auto& [ms, is] : instOf)
      for (const auto& [mo, io] : instOf) {
        if (ms == mo || is.first == io.first || !judged.count(ms) || !judged.count(mo)) continue;
        const uint32_t pid = store.pairId(img, ms, mo);
        const std::vector<int> none;
        const std::vector<int>& preds = pid != RelationshipStore::kNone && pid < predicatesOf.size() ? predicatesOf[pid] : none;
        PairEvidence& st = ev.pairs[{is.first, io.first}];
        if (st.answered.empty()) {
          st.answered.assign(P, 0);
          st.first = preds;
        }
        st.views++;
        st.emptyViews += preds.empty();
        for (int p : preds) st.answered[size_t(p)]++;
      }
  }
  return ev;
}

}  // namespace splatrel
