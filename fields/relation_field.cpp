#include "fields/relation_field.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <exception>
#include <stdexcept>
#include <thread>

#include "engine/io/image_io.h"
#include "fields/losses/contrastive_loss.h"
#include "fields/losses/head_cosine_loss.h"
#include "engine/raster/splat_rasterizer.h"
#include "fields/supervision/supervision_layout.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

Eigen::MatrixXf spanBasis(const std::vector<std::vector<float>>& vectors, int maxRank) {
  if (vectors.empty()) throw std::invalid_argument("spanBasis: no vectors");
  const Eigen::Index n = Eigen::Index(vectors.size()), d = Eigen::Index(vectors[0].size());
  Eigen::MatrixXd A(n, d);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index k = 0; k < d; ++k) A(i, k) = vectors[size_t(i)][size_t(k)];
  Eigen::BDCSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinV);
  const auto& s = svd.singularValues();
  Eigen::Index rank = 0;
  while (rank < s.size() && rank < maxRank && s(rank) > 1e-4 * s(0)) ++rank;
  Eigen::MatrixXd V = svd.matrixV().leftCols(rank);
  // A fixed sign per direction (largest entry positive), so the basis does not depend on the SVD's choice.
  for (Eigen::Index r = 0; r < rank; ++r) {
    Eigen::Index arg;
    V.col(r).cwiseAbs().maxCoeff(&arg);
    if (V(arg, r) < 0) V.col(r) *= -1.0;
  }
  return V.transpose().cast<float>();
}

RelationFieldObjective::RelationFieldObjective(const Dataset& data, const std::string& dataDir, const FieldOptions& o, uint32_t seed)
    : opt_(o), seed_(seed) {
  const std::string storePath = relationStorePath(dataDir, o.store);
  if (!fs::exists(storePath))
    throw std::runtime_error(storePath + ": no relationship store (build it with `splatrel supervise " + dataDir +
                             "`, or give --store FILE)");
  store_ = RelationshipStore::load(storePath);
  // Store images are the dataset's frames in order; training views are matched to them by image file stem.
  auto frames = supervisionFrames(dataDir);
  if (frames.size() != store_.images())
    throw std::runtime_error(storePath + ": " + std::to_string(store_.images()) + " images, but " + dataDir + " has " +
                             std::to_string(frames.size()) + " frames (rebuild it with splatrel supervise)");
  std::map<std::string, int> byStem;
  for (size_t i = 0; i < frames.size(); ++i) byStem[frames[i].stem] = int(i);
  for (const auto& v : data.train) {
    auto it = byStem.find(fs::path(v.imagePath).stem().string());
    int img = it == byStem.end() ? -1 : it->second;
    if (img >= 0 && store_.image(size_t(img)).maskArea.size() == 256) {
      bool any = false;
      for (int mk = 1; mk < 256; ++mk) any = any || store_.image(size_t(img)).maskArea[mk] > 0;
      if (!any) img = -1;
    }
    storeImage_.push_back(img);
  }
  if (supervisedViews() == 0) throw std::runtime_error(storePath + ": no training view of " + dataDir + " has masks in the store");
  PairSamplerOptions so;
  so.relatedFraction = float(o.relatedFraction);
  so.role = QueryRole::Subject;
  so.seed = seed;
  sampler_ = std::make_unique<PairSampler>(store_, so);

  dec_.encoderId = store_.encoderId();
  dec_.textDim = store_.dim();
  dec_.channels = uint32_t(o.channels);
  dec_.center = data.center;
  dec_.extent = data.extent;
  std::vector<std::vector<float>> table;
  for (uint32_t id = 0; id < store_.embeddings(); ++id) table.push_back(store_.embedding(id));
  dec_.relationBasis = spanBasis(table, o.basis);
  const int K = int(dec_.relationBasis.rows());
  if (o.design == "conditioned") {
    if (o.querySampler == "masks" && o.queries * o.renderDims > 256)
      throw std::runtime_error("--field-queries x --field-render-dims must be at most 256 (rendered channels)");
    dec_.relation = Mlp({dec_.relationInputs(), o.hidden, o.hidden, o.renderDims}, seed * 31u + 1u);
    std::mt19937 rng(seed * 31u + 4u);
    std::uniform_real_distribution<float> u(-1.0f, 1.0f);
    const float bound = std::sqrt(3.0f / float(o.renderDims));
    dec_.projection.resize(K, o.renderDims);
    for (Eigen::Index i = 0; i < dec_.projection.size(); ++i) dec_.projection.data()[i] = bound * u(rng);
    adamProjection_ = VectorAdam(size_t(dec_.projection.size()));
  } else {
    dec_.relation = Mlp({dec_.relationInputs(), o.hidden, o.hidden, K}, seed * 31u + 1u);
  }
  dec_.instance = Mlp({o.channels, o.instanceDim}, seed * 31u + 2u);
  adamRelation_ = VectorAdam(dec_.relation.params().size());
  adamInstance_ = VectorAdam(dec_.instance.params().size());
  if (store_.classes() > 0) {
    std::vector<std::vector<float>> classes;
    for (uint32_t c = 0; c < store_.classes(); ++c) classes.push_back(store_.classEmbedding(c));
    dec_.semanticBasis = spanBasis(classes, o.basis);
    dec_.semantic = Mlp({o.channels, o.hidden, int(dec_.semanticBasis.rows())}, seed * 31u + 3u);
    adamSemantic_ = VectorAdam(dec_.semantic.params().size());
    for (const auto& e : classes) {
      Eigen::VectorXf t = dec_.projectSemantic(e);
      float n = t.norm();
      classCoords_.push_back(n > 0 ? Eigen::VectorXf(t / n) : t);
    }
  }
  dec_.vocabularyCoords.resize(K, Eigen::Index(table.size()));
  for (size_t id = 0; id < table.size(); ++id) {
    Eigen::VectorXf t = dec_.project(table[id]);
    float n = t.norm();
    targetCoords_.push_back(n > 0 ? Eigen::VectorXf(t / n) : t);
    dec_.vocabulary.push_back(store_.phrase(uint32_t(id)));
    dec_.vocabularyCoords.col(Eigen::Index(id)) = targetCoords_.back();
  }
}

size_t RelationFieldObjective::supervisedViews() const {
  return size_t(std::count_if(storeImage_.begin(), storeImage_.end(), [](int i) { return i >= 0; }));
}

std::vector<uint8_t> RelationFieldObjective::featureRegions(const View& view, size_t trainIndex, int step) const {
  const int img = trainIndex < storeImage_.size() ? storeImage_[trainIndex] : -1;
  if (img < 0 || opt_.area >= 1.0 || (dec_.conditioned() && opt_.querySampler == "masks")) return {};
  const StoreImage& im = store_.image(size_t(img));
  const int W = view.camera.width, H = view.camera.height;
  const glm::uvec2 grid = SplatRasterizer::regionGrid(W, H);
  const uint32_t R = SplatRasterizer::kFeatureRegion;
  // Candidates: the regions holding the center of a masked cell.
  std::vector<uint8_t> candidate(size_t(grid.x) * grid.y, 0);
  for (int cy = 0; cy < im.height; ++cy)
    for (int cx = 0; cx < im.width; ++cx) {
      if (!im.seg[size_t(cy) * size_t(im.width) + size_t(cx)]) continue;
      const float sx = (float(cx) + 0.5f) * float(im.factor), sy = (float(cy) + 0.5f) * float(im.factor);
      const int x = std::min(W - 1, int(sx * float(W) / float(im.fullWidth))),
                y = std::min(H - 1, int(sy * float(H) / float(im.fullHeight)));
      candidate[size_t(uint32_t(y) / R) * grid.x + uint32_t(x) / R] = 1;
    }
  std::vector<uint32_t> ids;
  for (uint32_t r = 0; r < candidate.size(); ++r)
    if (candidate[r]) ids.push_back(r);
  std::vector<uint8_t> regions(candidate.size(), 0);
  const size_t k = std::min(ids.size(), std::max<size_t>(1, size_t(std::lround(opt_.area * double(ids.size())))));
  std::mt19937_64 pick((uint64_t(seed_) << 32) ^ (uint64_t(step) * 0xA24BAED4963EE407ull));
  for (size_t i = 0; i < k; ++i) {  // a partial Fisher-Yates, portable
    std::swap(ids[i], ids[i + size_t(pick() % (ids.size() - i))]);
    regions[ids[i]] = 1;
  }
  return regions;
}

float RelationFieldObjective::pairWeight(const PairSample& s) const {
  return s.sameMask ? float(opt_.selfWeight) : s.target == RelationshipStore::kNone ? float(opt_.noneWeight) : 1.0f;
}

void RelationFieldObjective::stepHeadAndProjection(const Eigen::MatrixXf& dProj) {
  adamRelation_.step(dec_.relation.params(), dec_.relation.grads(), opt_.lr);
  std::vector<float> pv(dec_.projection.data(), dec_.projection.data() + dec_.projection.size()),
      gv(dProj.data(), dProj.data() + dProj.size());
  adamProjection_.step(pv, gv, opt_.lr);
  std::copy(pv.begin(), pv.end(), dec_.projection.data());
}

double RelationFieldObjective::conditionedLossOnRays(const FeatureFrame& f, const std::vector<PairSample>& batch, const PointOf& pointOf,
                                                     std::vector<float>& grad, bool update) {
  // The paper's sampler on splats: each pair's query conditions the head on the Gaussians its ray pixel blends,
  // and the pixel's feature is their weighted sum, as the rasterizer would blend it (the weights of the step's
  // render, held fixed: the head's loss does not move the geometry).
  const size_t C = dec_.channels;
  std::vector<uint32_t> rays(batch.size());
  for (size_t b = 0; b < batch.size(); ++b) rays[b] = uint32_t(batch[b].ray);
  const PixelBlends bl = f.renderer->blends(rays, float(opt_.blendMin));
  lastColumns_ = bl.ids.size();
  if (bl.ids.empty()) return 0.0;
  const Eigen::Index cols = Eigen::Index(bl.ids.size()), D = dec_.projection.cols(), K = dec_.projection.rows();
  const auto& feat = f.model->group(ParamGroup::Features);
  const auto& mean = f.model->group(ParamGroup::Means);
  Eigen::MatrixXf X(dec_.relationInputs(), cols);
  for (size_t b = 0; b < batch.size(); ++b) {
    const glm::vec3 xq = pointOf(batch[b].query);
    const float* fq = &f.features[batch[b].query * C];
    for (uint32_t e = bl.offsets[b]; e < bl.offsets[b + 1]; ++e) {
      const size_t i = bl.ids[e];
      dec_.relationInput(&feat[i * C], fq, glm::vec3(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]), xq, X, Eigen::Index(e));
    }
  }
  const Eigen::MatrixXf& H = dec_.relation.forward(X);  // D x cols
  Eigen::MatrixXf dH = Eigen::MatrixXf::Zero(D, cols), dProj = Eigen::MatrixXf::Zero(K, D);
  const float invB = 1.0f / float(batch.size());
  double loss = 0;
  Eigen::VectorXf r(D), dz(K);
  for (size_t b = 0; b < batch.size(); ++b) {
    if (bl.offsets[b] == bl.offsets[b + 1]) continue;
    r.setZero();
    for (uint32_t e = bl.offsets[b]; e < bl.offsets[b + 1]; ++e) r += bl.weights[e] * H.col(Eigen::Index(e));
    const float w = pairWeight(batch[b]);
    loss += w * (1.0f - projectedCosineLoss(dec_.projection, r, targetCoords_[batch[b].target], -w * invB, dz, dProj));
    const Eigen::VectorXf dr = dec_.projection.transpose() * dz;
    for (uint32_t e = bl.offsets[b]; e < bl.offsets[b + 1]; ++e) dH.col(Eigen::Index(e)) = bl.weights[e] * dr;
  }
  dec_.relation.zeroGrads();
  const Eigen::MatrixXf dX = dec_.relation.backward(dH);
  auto& gg = gaussianFeatureGrads(f);
  for (size_t b = 0; b < batch.size(); ++b)
    for (uint32_t e = bl.offsets[b]; e < bl.offsets[b + 1]; ++e)
      for (size_t c = 0; c < C; ++c) {
        gg[size_t(bl.ids[e]) * C + c] += dX(Eigen::Index(c), Eigen::Index(e));
        grad[batch[b].query * C + c] += dX(Eigen::Index(C + c), Eigen::Index(e));
      }
  if (update) stepHeadAndProjection(dProj);
  return loss * invB;
}

double RelationFieldObjective::conditionedLossOnMasks(const FeatureFrame& f, const std::vector<PairSample>& batch, const PointOf& pointOf,
                                                      std::vector<float>& grad, bool update) {
  double relLoss = 0;
  const size_t C = dec_.channels;
  // The conditioned design (the paper's): the head gives every Gaussian a feature per query; the features of the
  // Q queries are rendered together (Q x D channels, one pass), projected to the basis and compared with the
  // targets at the ray pixels. Pairs are kept for Q query masks drawn uniformly among the batch's (seeded by the
  // step; by pair count the large masks would always win and small objects would never be queries), one query
  // pixel per mask (its first pair's).
  const GaussianModel& M = *f.model;
  const size_t N = M.count;
  std::map<int, size_t> perMark;
  for (const auto& s : batch) perMark[s.queryMark]++;
  std::vector<std::pair<size_t, int>> order;
  for (const auto& [m, n] : perMark) order.push_back({n, m});
  std::mt19937_64 pick((uint64_t(seed_) << 32) ^ (uint64_t(f.step) * 0xD1B54A32D192ED03ull));
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[size_t(pick() % i)]);  // Fisher-Yates, portable
  const size_t Q = std::min(size_t(opt_.queries), order.size());
  std::map<int, size_t> slotOf;
  std::vector<size_t> qPixel(Q, 0);
  for (size_t k = 0; k < Q; ++k) slotOf[order[k].second] = k;
  std::vector<bool> have(Q, false);
  std::vector<std::pair<const PairSample*, size_t>> used;
  for (const auto& s : batch) {
    auto it = slotOf.find(s.queryMark);
    if (it == slotOf.end()) continue;
    if (!have[it->second]) have[it->second] = true, qPixel[it->second] = s.query;
    used.push_back({&s, it->second});
  }
  lastPairs_ = used.size();
  const Eigen::Index D = dec_.projection.cols(), K = dec_.projection.rows();
  const size_t CH = Q * size_t(D);
  const auto& feat = M.group(ParamGroup::Features);
  const auto& mean = M.group(ParamGroup::Means);
  Eigen::MatrixXf X(dec_.relationInputs(), Eigen::Index(N * Q));
  for (size_t k = 0; k < Q; ++k) {
    const glm::vec3 xq = pointOf(qPixel[k]);
    const float* fq = &f.features[qPixel[k] * C];
    for (size_t i = 0; i < N; ++i)
      dec_.relationInput(&feat[i * C], fq, glm::vec3(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]), xq, X, Eigen::Index(k * N + i));
  }
  const Eigen::MatrixXf& H = dec_.relation.forward(X);  // D x (N Q)
  std::vector<float> values(N * CH);
  for (size_t k = 0; k < Q; ++k)
    for (size_t i = 0; i < N; ++i)
      for (Eigen::Index j = 0; j < D; ++j) values[i * CH + k * size_t(D) + size_t(j)] = H(j, Eigen::Index(k * N + i));
  const std::vector<float> R = f.renderer->render(values, uint32_t(CH));
  std::vector<float> G(R.size(), 0.0f);
  Eigen::MatrixXf dProj = Eigen::MatrixXf::Zero(K, D);
  const float invU = 1.0f / float(std::max<size_t>(1, used.size()));
  for (const auto& [sp, k] : used) {
    const PairSample& s = *sp;
    Eigen::Map<const Eigen::VectorXf> rr(&R[s.ray * CH + k * size_t(D)], D);
    const float w = pairWeight(s);
    Eigen::VectorXf dz;
    relLoss += w * (1.0f - projectedCosineLoss(dec_.projection, rr, targetCoords_[s.target], -w * invU, dz, dProj));
    Eigen::Map<Eigen::VectorXf>(&G[s.ray * CH + k * size_t(D)], D) += dec_.projection.transpose() * dz;
  }
  relLoss *= invU;
  const std::vector<float> dValues = f.renderer->backward(G);
  Eigen::MatrixXf dH(D, Eigen::Index(N * Q));
  for (size_t k = 0; k < Q; ++k)
    for (size_t i = 0; i < N; ++i)
      for (Eigen::Index j = 0; j < D; ++j) dH(j, Eigen::Index(k * N + i)) = dValues[i * CH + k * size_t(D) + size_t(j)];
  dec_.relation.zeroGrads();
  const Eigen::MatrixXf dX = dec_.relation.backward(dH);
  auto& gg = gaussianFeatureGrads(f);
  for (size_t k = 0; k < Q; ++k)
    for (size_t i = 0; i < N; ++i)
      for (size_t c = 0; c < C; ++c) {
        gg[i * C + c] += dX(Eigen::Index(c), Eigen::Index(k * N + i));
        grad[qPixel[k] * C + c] += dX(Eigen::Index(C + c), Eigen::Index(k * N + i));
      }
  if (update) stepHeadAndProjection(dProj);
  return relLoss;
}

double RelationFieldObjective::evaluate(const FeatureFrame& f, std::vector<float>& grad, bool update) {
  const int img = f.trainIndex < storeImage_.size() ? storeImage_[f.trainIndex] : -1;
  if (img < 0) return 0.0;
  const StoreImage& im = store_.image(size_t(img));
  const Camera& cam = f.view.camera;
  const int W = cam.width, H = cam.height;
  const size_t C = dec_.channels;
  auto pixelOf = [&](int sx, int sy) {  // store (full-resolution) pixel -> this view's pixel
    int x = std::min(W - 1, int((sx + 0.5f) * float(W) / float(im.fullWidth)));
    int y = std::min(H - 1, int((sy + 0.5f) * float(H) / float(im.fullHeight)));
    return size_t(y) * size_t(W) + size_t(x);
  };
  const uint64_t pairSeed = (uint64_t(seed_) << 32) ^ uint64_t(f.step) * 0x9E3779B97F4A7C15ull;
  // The step's regions (the trainer rendered the latents there): both pixels of every pair inside them.
  const std::vector<uint8_t> regions = featureRegions(f.view, f.trainIndex, f.step);
  const uint32_t gridX = SplatRasterizer::regionGrid(W, H).x, R = SplatRasterizer::kFeatureRegion;
  auto pairs = regions.empty() ? sampler_->sampleImage(uint32_t(img), opt_.pairs, pairSeed)
                               : sampler_->sampleImage(uint32_t(img), opt_.pairs, pairSeed, [&](int sx, int sy) {
                                   const size_t p = pixelOf(sx, sy);
                                   return regions[(p / size_t(W)) / R * gridX + (p % size_t(W)) / R] != 0;
                                 });
  const glm::mat4 c2w = glm::inverse(cam.viewmat);
  const PointOf pointOf = [&](size_t p) {
    float z = f.depth[p];
    glm::vec4 c(((float(p % size_t(W)) + 0.5f) - cam.cx) / cam.fx * z, ((float(p / size_t(W)) + 0.5f) - cam.cy) / cam.fy * z, z, 1.0f);
    return glm::vec3(c2w * c);
  };
  std::vector<PairSample> batch;
  batch.reserve(pairs.size());
  for (const auto& pp : pairs) {
    if (pp.target == RelationshipStore::kUnlabeled) continue;
    size_t r = pixelOf(pp.rayX, pp.rayY), q = pixelOf(pp.queryX, pp.queryY);
    if (f.alpha[r] < 0.5f || f.alpha[q] < 0.5f) continue;  // background pixels carry no field
    batch.push_back(
        {r, q, pp.target, im.markAt(pp.rayX, pp.rayY) == im.markAt(pp.queryX, pp.queryY), int(im.markAt(pp.queryX, pp.queryY))});
  }
  lastPairs_ = batch.size();
  if (batch.empty()) return 0.0;

  // The semantic term's pixels: each sampled pixel's mask class where the teacher named one.
  std::vector<std::pair<size_t, uint32_t>> px;
  if (dec_.hasSemantic() && opt_.semanticWeight > 0)
    for (const auto& pp : pairs) {
      if (pp.target == RelationshipStore::kUnlabeled) continue;
      for (auto [sx, sy] : {std::pair<int, int>{pp.rayX, pp.rayY}, std::pair<int, int>{pp.queryX, pp.queryY}}) {
        const uint32_t c = store_.markClass(size_t(img), im.markAt(sx, sy));
        const size_t p = pixelOf(sx, sy);
        if (c != RelationshipStore::kUnlabeled && f.alpha[p] >= 0.5f) px.push_back({p, c});
      }
    }
  // The instance and semantic losses (their own decoders and moments) on a second thread while this one takes the
  // relation's; their pixel gradients are added after the relation's, as one thread would.
  double instLoss = 0, semLoss = 0;
  Eigen::MatrixXf dXi, dXs;
  std::exception_ptr sideError;
  std::thread side([&] {
    try {
      if (opt_.instanceWeight > 0) instLoss = instanceLoss(f, batch, update, dXi);
      if (!px.empty()) semLoss = semanticLoss(f, px, update, dXs);
    } catch (...) {
      sideError = std::current_exception();
    }
  });
  struct Joiner {  // joins on every way out, an exception of the relation's loss included
    std::thread& t;
    ~Joiner() {
      if (t.joinable()) t.join();
    }
  } joiner{side};
  double relLoss = 0;
  if (dec_.conditioned()) {
    if (!f.model || !f.renderer || !f.gradGaussianFeatures)
      throw std::logic_error("the conditioned field design needs the trainer's channel renderer");
    relLoss = opt_.querySampler == "masks" ? conditionedLossOnMasks(f, batch, pointOf, grad, update)
                                           : conditionedLossOnRays(f, batch, pointOf, grad, update);
  } else {
    relLoss = factorizedRelationLoss(f, batch, pointOf, grad, update);
  }

  side.join();
  if (sideError) std::rethrow_exception(sideError);
  // The other losses' pixel gradients after the relation's, in the order of the single-threaded loop (same bits).
  for (Eigen::Index b = 0; b < dXi.cols() / 2; ++b)
    for (size_t c = 0; c < C; ++c) {
      grad[batch[size_t(b)].ray * C + c] += dXi(Eigen::Index(c), b);
      grad[batch[size_t(b)].query * C + c] += dXi(Eigen::Index(c), dXi.cols() / 2 + b);
    }
  for (Eigen::Index k = 0; k < dXs.cols(); ++k)
    for (size_t c = 0; c < C; ++c) grad[px[size_t(k)].first * C + c] += dXs(Eigen::Index(c), k);
  lastRelation_ = relLoss;
  lastInstance_ = instLoss;
  lastSemantic_ = semLoss;
  return relLoss + instLoss + semLoss;
}

// Relation: cosine loss in basis coordinates (the targets lie in the basis' span).
double RelationFieldObjective::factorizedRelationLoss(const FeatureFrame& f, const std::vector<PairSample>& batch, const PointOf& pointOf,
                                                      std::vector<float>& grad, bool update) {
  const size_t C = dec_.channels;
  const Eigen::Index B = Eigen::Index(batch.size());
  const float invB = 1.0f / float(B);
  Eigen::MatrixXf X(dec_.relationInputs(), B);
  for (Eigen::Index b = 0; b < B; ++b) {
    const PairSample& s = batch[size_t(b)];
    dec_.relationInput(&f.features[s.ray * C], &f.features[s.query * C], pointOf(s.ray), pointOf(s.query), X, b);
  }
  std::vector<const Eigen::VectorXf*> targets(batch.size());
  std::vector<float> weights(batch.size());
  for (size_t b = 0; b < batch.size(); ++b) {
    targets[b] = &targetCoords_[batch[b].target];
    weights[b] = pairWeight(batch[b]);
  }
  Eigen::MatrixXf dX;
  const double loss = headCosineLoss(dec_.relation, X, targets, weights, invB, dX) * invB;
  for (Eigen::Index b = 0; b < B; ++b) {
    const PairSample& s = batch[size_t(b)];
    for (size_t c = 0; c < C; ++c) {
      grad[s.ray * C + c] += dX(Eigen::Index(c), b);
      grad[s.query * C + c] += dX(Eigen::Index(C + c), b);
    }
  }
  if (update) adamRelation_.step(dec_.relation.params(), dec_.relation.grads(), opt_.lr);
  return loss;
}

// Instance: contrastive over the pairs, on L2-normalized embeddings (pulled together within a mask, pushed past
// the margin across masks).
double RelationFieldObjective::instanceLoss(const FeatureFrame& f, const std::vector<PairSample>& batch, bool update, Eigen::MatrixXf& dX) {
  const size_t C = dec_.channels;
  const Eigen::Index B = Eigen::Index(batch.size());
  const float invB = 1.0f / float(B);
  Eigen::MatrixXf Xi(Eigen::Index(C), 2 * B);
  for (Eigen::Index b = 0; b < B; ++b)
    for (size_t c = 0; c < C; ++c) {
      Xi(Eigen::Index(c), b) = f.features[batch[size_t(b)].ray * C + c];
      Xi(Eigen::Index(c), B + b) = f.features[batch[size_t(b)].query * C + c];
    }
  const Eigen::MatrixXf& U = dec_.instance.forward(Xi);
  std::vector<uint8_t> sameMask(batch.size());
  for (size_t b = 0; b < batch.size(); ++b) sameMask[b] = batch[b].sameMask ? 1 : 0;
  Eigen::MatrixXf dU;
  double loss = contrastiveLossGradient(U, sameMask, float(opt_.instanceMargin), float(opt_.instanceWeight) * invB, dU);
  loss *= opt_.instanceWeight * invB;
  dec_.instance.zeroGrads();
  dX = dec_.instance.backward(dU);
  if (update) adamInstance_.step(dec_.instance.params(), dec_.instance.grads(), opt_.lr);
  return loss;
}

// Semantic: cosine loss against the teacher's class name of each sampled pixel's mask.
double RelationFieldObjective::semanticLoss(const FeatureFrame& f, const std::vector<std::pair<size_t, uint32_t>>& px, bool update,
                                            Eigen::MatrixXf& dX) {
  const size_t C = dec_.channels;
  const Eigen::Index N = Eigen::Index(px.size());
  Eigen::MatrixXf Xs(Eigen::Index(C), N);
  for (Eigen::Index k = 0; k < N; ++k)
    for (size_t c = 0; c < C; ++c) Xs(Eigen::Index(c), k) = f.features[px[size_t(k)].first * C + c];
  std::vector<const Eigen::VectorXf*> targets(px.size());
  for (size_t k = 0; k < px.size(); ++k) targets[k] = &classCoords_[px[k].second];
  const double loss =
      headCosineLoss(dec_.semantic, Xs, targets, std::vector<float>(px.size(), 1.0f), float(opt_.semanticWeight) / float(N), dX) *
      (opt_.semanticWeight / double(N));
  if (update) adamSemantic_.step(dec_.semantic.params(), dec_.semantic.grads(), opt_.lr);
  return loss;
}

namespace {
void putFloats(std::string& out, const float* p, size_t n) { out.append(reinterpret_cast<const char*>(p), n * 4); }
// FNV-1a over the bases' bytes: a checkpoint's decoders only mean something in the bases they were trained in.
uint64_t basisFingerprint(const FieldDecoders& d) {
  uint64_t h = 1469598103934665603ull;
  auto mix = [&](const Eigen::MatrixXf& m) {
    const auto* p = reinterpret_cast<const unsigned char*>(m.data());
    for (size_t i = 0; i < size_t(m.size()) * sizeof(float); ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  mix(d.relationBasis);
  mix(d.semanticBasis);
  return h;
}
}  // namespace

std::string RelationFieldObjective::saveState() const {
  std::string out;
  const uint64_t fp = basisFingerprint(dec_);
  out.append(reinterpret_cast<const char*>(&fp), 8);
  const auto& rp = dec_.relation.params();
  const auto& ip = dec_.instance.params();
  const auto& sp = dec_.semantic.params();
  uint64_t n[3] = {rp.size(), ip.size(), dec_.hasSemantic() ? sp.size() : 0};
  out.append(reinterpret_cast<const char*>(n), 24);
  putFloats(out, rp.data(), rp.size());
  putFloats(out, ip.data(), ip.size());
  if (n[2]) putFloats(out, sp.data(), sp.size());
  adamRelation_.save(out);
  adamInstance_.save(out);
  if (n[2]) adamSemantic_.save(out);
  if (dec_.conditioned()) {
    putFloats(out, dec_.projection.data(), size_t(dec_.projection.size()));
    adamProjection_.save(out);
  }
  return out;
}

void RelationFieldObjective::loadState(const std::string& b, const std::string& where) {
  if (b.empty()) return;  // a checkpoint from before the fields started: decoders as initialized
  ByteReader in(b, where + ": field state");
  if (in.scalar<uint64_t>("the store's fingerprint") != basisFingerprint(dec_))
    throw std::runtime_error(where +
                             ": the checkpoint's fields were trained on another relationship store (was it rebuilt since?); fit afresh");
  auto& rp = dec_.relation.params();
  auto& ip = dec_.instance.params();
  auto& sp = dec_.semantic.params();
  uint64_t n[3];
  in.into(n, 3, "the decoders' sizes");
  if (n[0] != rp.size() || n[1] != ip.size() || n[2] != (dec_.hasSemantic() ? sp.size() : 0))
    throw std::runtime_error(where +
                             ": the checkpoint's field decoders have other sizes than this run's (resume with the same field options)");
  in.into(rp.data(), n[0], "the relation decoder");
  in.into(ip.data(), n[1], "the instance decoder");
  if (n[2]) in.into(sp.data(), n[2], "the semantic decoder");
  adamRelation_.load(in);
  adamInstance_.load(in);
  if (n[2]) adamSemantic_.load(in);
  if (dec_.conditioned()) {
    in.into(dec_.projection.data(), uint64_t(dec_.projection.size()), "the projection");
    adamProjection_.load(in);
  }
}

void RelationFieldObjective::writeOutputs(const std::string& runDir) const { dec_.save((fs::path(runDir) / "fields.bin").string()); }

std::string RelationFieldObjective::progress() const {
  char buf[128];
  if (dec_.conditioned() && opt_.querySampler == "pairs")
    std::snprintf(buf, sizeof buf, "rel %.4f inst %.4f sem %.4f (%zu pairs, %zu head columns)", lastRelation_, lastInstance_, lastSemantic_,
                  lastPairs_, lastColumns_);
  else std::snprintf(buf, sizeof buf, "rel %.4f inst %.4f sem %.4f (%zu pairs)", lastRelation_, lastInstance_, lastSemantic_, lastPairs_);
  return buf;
}

}  // namespace splatrel
