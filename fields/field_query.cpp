#include "fields/field_query.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>
#include <thread>

namespace splatrel {

FieldView renderFieldView(SplatRasterizer& raster, GaussianDeviceArrays& dev, const GaussianModel& model, const Camera& cam, int shDegree,
                          const glm::vec3& background) {
  if (raster.featureChannels() != model.featureChannels) throw std::logic_error("renderFieldView: rasterizer and model channels differ");
  FieldView v;
  v.camera = cam;
  dev.upload(model);
  raster.forward(cam, dev, model.count, shDegree, background);
  auto rgbt = raster.readRgbT();
  const size_t P = size_t(cam.width) * cam.height;
  v.rgb.resize(P * 3);
  v.alpha.resize(P);
  v.depth = raster.readDepth();
  v.features = raster.readFeatures();
  v.points.resize(P);
  const glm::mat4 c2w = glm::inverse(cam.viewmat);
  for (size_t p = 0; p < P; ++p) {
    for (int k = 0; k < 3; ++k) v.rgb[p * 3 + k] = rgbt[p * 4 + k];
    v.alpha[p] = 1.0f - rgbt[p * 4 + 3];
    v.depth[p] = v.alpha[p] > 1e-4f ? v.depth[p] / v.alpha[p] : 0.0f;
    const float z = v.depth[p];
    glm::vec4 c(((float(p % size_t(cam.width)) + 0.5f) - cam.cx) / cam.fx * z,
                ((float(p / size_t(cam.width)) + 0.5f) - cam.cy) / cam.fy * z, z, 1.0f);
    v.points[p] = glm::vec3(c2w * c);
  }
  return v;
}

QueryPoint queryAtPixel(const FieldView& v, int x, int y) {
  const Camera& c = v.camera;
  if (x < 0 || y < 0 || x >= c.width || y >= c.height)
    throw std::runtime_error("click " + std::to_string(x) + "," + std::to_string(y) + " is outside the " + std::to_string(c.width) + "x" +
                             std::to_string(c.height) + " image");
  const size_t p = size_t(y) * c.width + x;
  if (v.alpha[p] < 0.5f)
    throw std::runtime_error("click " + std::to_string(x) + "," + std::to_string(y) + " is on background (alpha " +
                             std::to_string(v.alpha[p]) + "): click on an object");
  const size_t C = v.features.size() / (size_t(c.width) * c.height);
  QueryPoint q;
  q.position = v.points[p];
  q.feature.assign(v.features.begin() + long(p * C), v.features.begin() + long((p + 1) * C));
  return q;
}

QueryPoint queryAtPoint(const GaussianModel& m, const glm::vec3& x) {
  const size_t C = m.featureChannels;
  if (C == 0) throw std::runtime_error("the model has no feature channels");
  const auto& mean = m.group(ParamGroup::Means);
  const auto& ls = m.group(ParamGroup::LogScales);
  const auto& quat = m.group(ParamGroup::Quats);
  const auto& op = m.group(ParamGroup::OpacityLogits);
  const auto& feat = m.group(ParamGroup::Features);
  std::vector<double> acc(C, 0.0);
  double total = 0, nearest = 1e30;
  for (size_t i = 0; i < m.count; ++i) {
    const glm::vec3 d = x - glm::vec3(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]);
    nearest = std::min(nearest, double(glm::length(d)));
    const glm::vec3 s(std::exp(ls[3 * i]), std::exp(ls[3 * i + 1]), std::exp(ls[3 * i + 2]));
    if (glm::length(d) > 3.0f * std::max({s.x, s.y, s.z})) continue;
    const glm::vec3 local = glm::transpose(rotationOfQuat(&quat[4 * i])) * d / s;  // in units of the Gaussian's axes
    const float q = glm::dot(local, local);
    if (q > 9.0f) continue;
    const double w = sigmoid(double(op[i])) * std::exp(-0.5 * double(q));
    total += w;
    for (size_t c = 0; c < C; ++c) acc[c] += w * double(feat[i * C + c]);
  }
  if (total < 1e-4) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "point %.4g,%.4g,%.4g is in empty space: no Gaussian covers it (the nearest center is %.3g away)", x.x,
                  x.y, x.z, nearest);
    throw std::runtime_error(buf);
  }
  QueryPoint qp;
  qp.position = x;
  qp.feature.resize(C);
  for (size_t c = 0; c < C; ++c) qp.feature[c] = float(acc[c] / total);
  return qp;
}

std::unique_ptr<TextEncoder> queryTextEncoder(const FieldDecoders& dec, const std::string& spec, const std::string& apiKey) {
  std::string s = spec;
  if (s.empty()) {
    if (dec.encoderId.rfind("hash-v1-", 0) == 0) s = "hash-v1";
    else if (dec.encoderId.rfind("hash-", 0) == 0) s = "hash";
    else if (dec.encoderId.rfind("wordnet-", 0) == 0) s = "wordnet";
    else
      throw std::runtime_error("the field was trained with text encoder '" + dec.encoderId +
                               "': give the same one with --text-encoder table:FILE or http:URL");
  }
  auto enc = makeTextEncoder(s, "jina-embeddings-v3", apiKey);
  if (enc->id() != dec.encoderId)
    throw std::runtime_error("text encoder '" + enc->id() + "' differs from the field's '" + dec.encoderId +
                             "' (the store was built with it)");
  return enc;
}

namespace {
std::string normalizedPhrase(const std::string& t) {
  std::string o;
  for (char c : t) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (std::isspace(u)) {
      if (!o.empty() && o.back() != ' ') o += ' ';
    } else {
      o += char(std::tolower(u));
    }
  }
  while (!o.empty() && o.back() == ' ') o.pop_back();
  return o;
}

// rho per column of Y (K x n) into out: sigmoid(T (max cos to a positive - max cos to a negative)).
void scoreOutputs(const Eigen::MatrixXf& Y, Eigen::Index n, const Eigen::MatrixXf& posT, const Eigen::MatrixXf& negT, float T, float* out) {
  const Eigen::MatrixXf P = posT * Y.leftCols(n), N = negT * Y.leftCols(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const float yn = std::max(Y.col(k).norm(), 1e-8f);
    const float pos = P.col(k).maxCoeff() / yn;
    const float neg = N.rows() ? N.col(k).maxCoeff() / yn : -1.0f;
    out[k] = 1.0f / (1.0f + std::exp(-T * (pos - neg)));
  }
}
}  // namespace

RelationTerms relationTerms(const FieldDecoders& dec, const std::string& text, const std::vector<float>& phrase,
                            const std::vector<std::vector<float>>& negatives, RelevancyMode mode) {
  RelationTerms t;
  const Eigen::Index K = dec.relationBasis.rows();
  std::vector<Eigen::VectorXf> pos, neg;
  for (const auto& n : negatives) neg.push_back(dec.project(n));
  if (mode == RelevancyMode::Vocabulary && !dec.vocabulary.empty()) {
    const std::string key = normalizedPhrase(text);
    std::vector<Eigen::Index> others;
    for (size_t s = 0; s < dec.vocabulary.size(); ++s) {
      bool holds = false;
      for (const auto& p : phrasePredicates(dec.vocabulary[s])) holds = holds || normalizedPhrase(p) == key;
      if (holds) pos.push_back(dec.vocabularyCoords.col(Eigen::Index(s))), t.matched.push_back(dec.vocabulary[s]);
      else others.push_back(Eigen::Index(s));
    }
    t.vocabulary = !pos.empty();
    if (t.vocabulary)
      for (Eigen::Index s : others) neg.push_back(dec.vocabularyCoords.col(s));
  }
  if (!t.vocabulary) pos.assign(1, dec.project(phrase));
  t.positives.resize(K, Eigen::Index(pos.size()));
  for (size_t i = 0; i < pos.size(); ++i) t.positives.col(Eigen::Index(i)) = pos[i];
  t.negatives.resize(K, Eigen::Index(neg.size()));
  for (size_t i = 0; i < neg.size(); ++i) t.negatives.col(Eigen::Index(i)) = neg[i];
  return t;
}

std::vector<float> relationRelevancyOfInputs(const FieldDecoders& dec, const Eigen::MatrixXf& X, const RelationTerms& terms,
                                             float temperature) {
  const Eigen::MatrixXf Y = dec.conditioned() ? Eigen::MatrixXf(dec.projection * dec.relation.apply(X)) : dec.relation.apply(X);
  std::vector<float> out(size_t(X.cols()));
  scoreOutputs(Y, Y.cols(), terms.positives.transpose(), terms.negatives.transpose(), temperature, out.data());
  return out;
}

RelationScorer::RelationScorer(const FieldDecoders& dec, const QueryPoint& query, QueryRole role, const RelationTerms& terms,
                               float temperature)
    : dec_(&dec), positivesT_(terms.positives.transpose()), negativesT_(terms.negatives.transpose()), temperature_(temperature) {
  if (query.feature.size() != dec.channels) throw std::runtime_error("the query's latent has other channels than the field");
  // Decoder input: [F_ray (C), F_query (C), x_ray (3), x_query (3)]; the query fills one side.
  const int C = int(dec.channels);
  const bool querySide = role == QueryRole::Subject;  // subject: the query is the decoder's query, the point the ray
  std::vector<int> rows;
  Eigen::VectorXf values(C + 3);
  for (int c = 0; c < C; ++c) {
    rows.push_back(querySide ? C + c : c);
    values(c) = query.feature[size_t(c)];
  }
  for (int k = 0; k < 3; ++k) {
    rows.push_back(querySide ? 2 * C + 3 + k : 2 * C + k);
    values(C + k) = (query.position[k] - dec.center[k]) / dec.extent;
  }
  folded_ = dec.relation.withFixedInputs(rows, values);
}

template <class Sink>
void RelationScorer::forChunks(size_t n, const float* features, size_t stride, const float* positions, const size_t* index,
                               unsigned threads, Sink sink) const {
  const size_t C = dec_->channels;
  const float inv = 1.0f / dec_->extent;
  const glm::vec3 center = dec_->center;
  const size_t chunk = 1024;
  auto work = [&](size_t begin, size_t end) {
    Eigen::MatrixXf X(Eigen::Index(C + 3), Eigen::Index(chunk)), h0, h1, Y, Z;
    for (size_t a = begin; a < end; a += chunk) {
      const size_t m = std::min(chunk, end - a);
      for (size_t k = 0; k < m; ++k) {
        const size_t i = index ? index[a + k] : a + k;
        float* col = X.col(Eigen::Index(k)).data();
        std::copy(features + i * stride, features + i * stride + C, col);
        for (int d = 0; d < 3; ++d) col[C + size_t(d)] = (positions[3 * i + size_t(d)] - center[d]) * inv;
      }
      folded_.applyInto(X.leftCols(Eigen::Index(m)), h0, h1, Y);
      sink(a, Eigen::Index(m), Y, Z);
    }
  };
  if (threads == 0) threads = std::clamp(std::thread::hardware_concurrency(), 1u, 8u);
  const size_t blocks = (n + chunk - 1) / chunk;
  threads = unsigned(std::min<size_t>(threads, std::max<size_t>(1, blocks / 2)));
  if (threads <= 1) {
    work(0, n);
    return;
  }
  std::vector<std::thread> pool;
  const size_t per = (blocks + threads - 1) / threads * chunk;
  for (unsigned t = 1; t < threads; ++t) {
    const size_t b = std::min(n, per * t), e = std::min(n, per * (t + 1));
    if (b < e) pool.emplace_back(work, b, e);
  }
  work(0, std::min(n, per));
  for (auto& t : pool) t.join();
}

void RelationScorer::score(size_t n, const float* features, size_t stride, const float* positions, const size_t* index, float* out,
                           unsigned threads) const {
  forChunks(n, features, stride, positions, index, threads, [&](size_t a, Eigen::Index m, const Eigen::MatrixXf& Y, Eigen::MatrixXf& Z) {
    if (dec_->conditioned()) {  // head features -> basis coordinates
      Z.noalias() = dec_->projection * Y.leftCols(m);
      scoreOutputs(Z, m, positivesT_, negativesT_, temperature_, out + a);
    } else {
      scoreOutputs(Y, m, positivesT_, negativesT_, temperature_, out + a);
    }
  });
}

void RelationScorer::headOutputs(size_t n, const float* features, size_t stride, const float* positions, float* out,
                                 unsigned threads) const {
  forChunks(n, features, stride, positions, nullptr, threads, [&](size_t a, Eigen::Index m, const Eigen::MatrixXf& Y, Eigen::MatrixXf&) {
    for (Eigen::Index k = 0; k < m; ++k) std::copy(Y.col(k).data(), Y.col(k).data() + Y.rows(), out + (a + size_t(k)) * size_t(Y.rows()));
  });
}

std::vector<float> conditionedRelationRelevancy(SplatRasterizer& raster, GaussianDeviceArrays& dev, const GaussianModel& model,
                                                int shDegree, const glm::vec3& background, const FieldDecoders& dec, const FieldView& view,
                                                const QueryPoint& query, QueryRole role, const RelationTerms& terms, float temperature) {
  if (!dec.conditioned()) throw std::logic_error("conditionedRelationRelevancy: the field is factorized");
  const size_t D = size_t(dec.projection.cols()), N = model.count;
  if (raster.featureChannels() != D) throw std::logic_error("conditionedRelationRelevancy: the rasterizer must render the head's channels");
  RelationScorer scorer(dec, query, role, terms, temperature);
  GaussianModel m = model;
  m.featureChannels = uint32_t(D);
  m.group(ParamGroup::Features).assign(N * D, 0.0f);
  scorer.headOutputs(N, model.group(ParamGroup::Features).data(), model.featureChannels, model.group(ParamGroup::Means).data(),
                     m.group(ParamGroup::Features).data());
  dev.upload(m);
  raster.forward(view.camera, dev, N, shDegree, background);
  const std::vector<float> R = raster.readFeatures();
  std::vector<size_t> fg;
  for (size_t p = 0; p < view.alpha.size(); ++p)
    if (view.alpha[p] >= 0.5f) fg.push_back(p);
  Eigen::MatrixXf Rm(Eigen::Index(D), Eigen::Index(fg.size()));
  for (size_t k = 0; k < fg.size(); ++k) std::copy(&R[fg[k] * D], &R[fg[k] * D] + D, Rm.col(Eigen::Index(k)).data());
  const Eigen::MatrixXf Z = dec.projection * Rm;
  std::vector<float> rho(fg.size()), out(view.alpha.size(), 0.0f);
  scoreOutputs(Z, Z.cols(), terms.positives.transpose(), terms.negatives.transpose(), temperature, rho.data());
  for (size_t k = 0; k < fg.size(); ++k) out[fg[k]] = rho[k];
  return out;
}

std::vector<float> gaussianRelationRelevancy(const FieldDecoders& dec, const GaussianModel& m, const QueryPoint& query, QueryRole role,
                                             const RelationTerms& terms, float temperature) {
  if (m.featureChannels != dec.channels) throw std::runtime_error("the model's feature channels differ from the field's");
  std::vector<float> out(m.count);
  RelationScorer(dec, query, role, terms, temperature)
      .score(m.count, m.group(ParamGroup::Features).data(), dec.channels, m.group(ParamGroup::Means).data(), nullptr, out.data());
  return out;
}

std::vector<float> objectRelevancy(const FieldDecoders& dec, const FieldView& v, const std::vector<float>& phrase,
                                   const std::vector<std::vector<float>>& negatives, float temperature) {
  if (!dec.hasSemantic())
    throw std::runtime_error(
        "the field has no semantic head (its store held no class names: rebuild it with splatrel supervise and fit again)");
  const size_t P = v.alpha.size(), C = dec.channels;
  const Eigen::VectorXf q = dec.projectSemantic(phrase);
  std::vector<Eigen::VectorXf> neg;
  for (const auto& n : negatives) neg.push_back(dec.projectSemantic(n));
  std::vector<float> out(P, 0.0f);
  for (size_t a = 0; a < P; a += 16384) {
    const size_t n = std::min<size_t>(16384, P - a);
    Eigen::MatrixXf X{Eigen::Index(C), Eigen::Index(n)};
    for (size_t k = 0; k < n; ++k)
      for (size_t c = 0; c < C; ++c) X(Eigen::Index(c), Eigen::Index(k)) = v.features[(a + k) * C + c];
    const Eigen::MatrixXf Y = dec.semantic.apply(X);
    for (size_t k = 0; k < n; ++k) {
      if (v.alpha[a + k] < 0.5f) continue;
      const float yn = std::max(Y.col(Eigen::Index(k)).norm(), 1e-8f);
      const float cq = Y.col(Eigen::Index(k)).dot(q) / yn;
      float rho = 1.0f;
      for (const auto& nv : neg) rho = std::min(rho, 1.0f / (1.0f + std::exp(-temperature * (cq - Y.col(Eigen::Index(k)).dot(nv) / yn))));
      out[a + k] = rho;
    }
  }
  return out;
}

std::vector<float> relationRelevancy(const FieldDecoders& dec, const FieldView& v, const QueryPoint& query, QueryRole role,
                                     const RelationTerms& terms, float temperature) {
  const size_t P = v.alpha.size(), C = dec.channels;
  if (v.features.size() != P * C) throw std::runtime_error("the view's feature channels differ from the field's");
  std::vector<size_t> fg;
  for (size_t p = 0; p < P; ++p)
    if (v.alpha[p] >= 0.5f) fg.push_back(p);
  std::vector<float> rho(fg.size()), out(P, 0.0f);
  static_assert(sizeof(glm::vec3) == 3 * sizeof(float));
  RelationScorer(dec, query, role, terms, temperature).score(fg.size(), v.features.data(), C, &v.points[0].x, fg.data(), rho.data());
  for (size_t k = 0; k < fg.size(); ++k) out[fg[k]] = rho[k];
  return out;
}

}  // namespace splatrel
