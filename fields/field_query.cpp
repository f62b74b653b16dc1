#include "fields/field_query.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace splatrel {

FieldView renderFieldView(SplatRasterizer& raster, GaussianDeviceArrays& dev, const GaussianModel& model, const Camera& cam,
                          int shDegree, const glm::vec3& background) {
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
    glm::vec4 c(((float(p % size_t(cam.width)) + 0.5f) - cam.cx) / cam.fx * z, ((float(p / size_t(cam.width)) + 0.5f) - cam.cy) / cam.fy * z, z, 1.0f);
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
    throw std::runtime_error("click " + std::to_string(x) + "," + std::to_string(y) + " is on background (alpha " + std::to_string(v.alpha[p]) +
                             "): click on an object");
  const size_t C = v.features.size() / (size_t(c.width) * c.height);
  QueryPoint q;
  q.position = v.points[p];
  q.feature.assign(v.features.begin() + long(p * C), v.features.begin() + long((p + 1) * C));
  return q;
}

std::unique_ptr<TextEncoder> queryTextEncoder(const FieldDecoders& dec, const std::string& spec) {
  std::string s = spec;
  if (s.empty()) {
    if (dec.encoderId.rfind("hash-", 0) == 0) s = "hash";
    else
      throw std::runtime_error("the field was trained with text encoder '" + dec.encoderId +
                               "': give the same one with --text-encoder table:FILE or http:URL");
  }
  auto enc = makeTextEncoder(s);
  if (enc->id() != dec.encoderId)
    throw std::runtime_error("text encoder '" + enc->id() + "' differs from the field's '" + dec.encoderId + "' (the store was built with it)");
  return enc;
}

std::vector<float> relationRelevancyOfInputs(const FieldDecoders& dec, const Eigen::MatrixXf& X, const std::vector<float>& phrase,
                                             const std::vector<std::vector<float>>& negatives, float temperature) {
  const Eigen::VectorXf q = dec.project(phrase);
  std::vector<Eigen::VectorXf> neg;
  for (const auto& n : negatives) neg.push_back(dec.project(n));
  // Only dot products of y with a few vectors and |y| are needed: y itself is K values per column.
  const Eigen::MatrixXf Y = dec.relation.apply(X);
  std::vector<float> out(size_t(X.cols()));
  for (Eigen::Index b = 0; b < X.cols(); ++b) {
    const float yn = std::max(Y.col(b).norm(), 1e-8f);
    const float cq = Y.col(b).dot(q) / yn;
    float rho = 1.0f;
    for (const auto& nv : neg) {
      const float cn = Y.col(b).dot(nv) / yn;
      rho = std::min(rho, 1.0f / (1.0f + std::exp(-temperature * (cq - cn))));
    }
    out[size_t(b)] = rho;
  }
  return out;
}

std::vector<float> gaussianRelationRelevancy(const FieldDecoders& dec, const GaussianModel& m, const QueryPoint& query, QueryRole role,
                                             const std::vector<float>& phrase, const std::vector<std::vector<float>>& negatives,
                                             float temperature) {
  if (m.featureChannels != dec.channels) throw std::runtime_error("the model's feature channels differ from the field's");
  const size_t C = dec.channels;
  const auto& feat = m.group(ParamGroup::Features);
  const auto& mean = m.group(ParamGroup::Means);
  std::vector<float> out(m.count);
  for (size_t a = 0; a < m.count; a += 16384) {
    const size_t n = std::min<size_t>(16384, m.count - a);
    Eigen::MatrixXf X{Eigen::Index(dec.relationInputs()), Eigen::Index(n)};
    for (size_t k = 0; k < n; ++k) {
      const size_t i = a + k;
      const glm::vec3 x(mean[3 * i], mean[3 * i + 1], mean[3 * i + 2]);
      if (role == QueryRole::Subject) dec.relationInput(&feat[i * C], query.feature.data(), x, query.position, X, Eigen::Index(k));
      else dec.relationInput(query.feature.data(), &feat[i * C], query.position, x, X, Eigen::Index(k));
    }
    auto r = relationRelevancyOfInputs(dec, X, phrase, negatives, temperature);
    std::copy(r.begin(), r.end(), out.begin() + long(a));
  }
  return out;
}

std::vector<float> objectRelevancy(const FieldDecoders& dec, const FieldView& v, const std::vector<float>& phrase,
                                   const std::vector<std::vector<float>>& negatives, float temperature) {
  if (!dec.hasSemantic()) throw std::runtime_error("the field has no semantic head (its store held no class names: rebuild it with splatrel supervise and fit again)");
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
                                     const std::vector<float>& phrase, const std::vector<std::vector<float>>& negatives, float temperature) {
  const size_t P = v.alpha.size(), C = dec.channels;
  if (v.features.size() != P * C) throw std::runtime_error("the view's feature channels differ from the field's");
  std::vector<size_t> fg;
  for (size_t p = 0; p < P; ++p)
    if (v.alpha[p] >= 0.5f) fg.push_back(p);
  std::vector<float> out(P, 0.0f);
  // Chunks bound the decoder's working memory on large views.
  const size_t chunk = 16384;
  for (size_t a = 0; a < fg.size(); a += chunk) {
    const size_t n = std::min(chunk, fg.size() - a);
    Eigen::MatrixXf X(dec.relationInputs(), Eigen::Index(n));
    for (size_t k = 0; k < n; ++k) {
      const size_t p = fg[a + k];
      if (role == QueryRole::Subject) dec.relationInput(&v.features[p * C], query.feature.data(), v.points[p], query.position, X, Eigen::Index(k));
      else dec.relationInput(query.feature.data(), &v.features[p * C], query.position, v.points[p], X, Eigen::Index(k));
    }
    auto r = relationRelevancyOfInputs(dec, X, phrase, negatives, temperature);
    for (size_t k = 0; k < n; ++k) out[fg[a + k]] = r[k];
  }
  return out;
}

}  // namespace splatrel
