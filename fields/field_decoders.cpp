#include "fields/field_decoders.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>

#include "engine/io/byte_io.h"
#include "engine/io/image_io.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

void FieldDecoders::relationInput(const float* fRay, const float* fQuery, const glm::vec3& xRay, const glm::vec3& xQuery,
                                  Eigen::MatrixXf& X, Eigen::Index col) const {
  const Eigen::Index C = Eigen::Index(channels);
  for (Eigen::Index c = 0; c < C; ++c) {
    X(c, col) = fRay[c];
    X(C + c, col) = fQuery[c];
  }
  const float inv = 1.0f / extent;
  for (int k = 0; k < 3; ++k) {
    X(2 * C + k, col) = (xRay[k] - center[k]) * inv;
    X(2 * C + 3 + k, col) = (xQuery[k] - center[k]) * inv;
  }
}

Eigen::VectorXf FieldDecoders::projectSemantic(const std::vector<float>& e) const {
  if (!hasSemantic()) throw std::runtime_error("the field has no semantic head (its store held no class names)");
  if (int(e.size()) != textDim)
    throw std::invalid_argument("a text embedding of " + std::to_string(e.size()) + " values, the field has " + std::to_string(textDim));
  return semanticBasis * Eigen::Map<const Eigen::VectorXf>(e.data(), Eigen::Index(e.size()));
}

Eigen::VectorXf FieldDecoders::project(const std::vector<float>& e) const {
  if (int(e.size()) != textDim)
    throw std::invalid_argument("a text embedding of " + std::to_string(e.size()) + " values, the field has " + std::to_string(textDim));
  return relationBasis * Eigen::Map<const Eigen::VectorXf>(e.data(), Eigen::Index(e.size()));
}

namespace {
const char kFieldsMagic[] = "splatrel-fields 1\n";

void putFloats(std::string& out, const float* p, size_t n) { out.append(reinterpret_cast<const char*>(p), n * 4); }
}  // namespace

void FieldDecoders::save(const std::string& path) const {
  json h{{"encoder_id", encoderId},
         {"text_dim", textDim},
         {"channels", channels},
         {"center", {center.x, center.y, center.z}},
         {"extent", extent},
         {"basis_rows", relationBasis.rows()},
         {"relation_sizes", relation.sizes()},
         {"instance_sizes", instance.sizes()},
         {"semantic_basis_rows", semanticBasis.rows()},
         {"semantic_sizes", hasSemantic() ? semantic.sizes() : std::vector<int>{}},
         {"vocabulary", vocabulary},
         {"design", conditioned() ? "conditioned" : "factorized"},
         {"projection_dims", projection.cols()}};
  std::string head = h.dump();
  std::string out = kFieldsMagic;
  uint32_t hn = uint32_t(head.size());
  out.append(reinterpret_cast<const char*>(&hn), 4);
  out += head;
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> B = relationBasis;
  putFloats(out, B.data(), size_t(B.size()));
  putFloats(out, relation.params().data(), relation.params().size());
  putFloats(out, instance.params().data(), instance.params().size());
  if (hasSemantic()) {
    Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> S = semanticBasis;
    putFloats(out, S.data(), size_t(S.size()));
    putFloats(out, semantic.params().data(), semantic.params().size());
  }
  if (!vocabulary.empty()) putFloats(out, vocabularyCoords.data(), size_t(vocabularyCoords.size()));  // column-major, K per set
  if (conditioned()) putFloats(out, projection.data(), size_t(projection.size()));                    // column-major, K x D
  writeFileAtomic(path, out);
}

namespace {
// A header integer (a JSON float such as 1e308 would be undefined behaviour converted to int), clamped to int's
// range for the checks that follow.
long long integer(const json& v, const char* what) {
  if (!v.is_number_integer()) throw std::runtime_error(std::string(what) + ": expected an integer");
  if (v.is_number_unsigned()) return (long long)std::min<unsigned long long>(v.get<unsigned long long>(), 1ull << 31);
  return std::clamp<long long>(v.get<long long>(), -(1ll << 31), 1ll << 31);
}
std::vector<int> integers(const json& v, const char* what) {
  if (!v.is_array()) throw std::runtime_error(std::string(what) + ": expected a list of integers");
  std::vector<int> out;
  for (const auto& x : v) out.push_back(int(std::clamp<long long>(integer(x, what), -(1ll << 30), 1ll << 30)));
  return out;
}
}  // namespace

FieldDecoders FieldDecoders::load(const std::string& path) {
  if (!fs::exists(path)) throw std::runtime_error(path + ": not found (was the run fitted with --fields?)");
  const std::string b = readFileBytes(path);
  const size_t m = sizeof kFieldsMagic - 1;
  ByteReader in(b, path);
  in.expect(kFieldsMagic, m, "not a splatrel fields file");
  const uint32_t hn = in.scalar<uint32_t>("the header's length");
  json h = json::parse(in.bytes(hn, "the header"), nullptr, false);
  if (h.is_discarded() || !h.is_object()) throw std::runtime_error(path + ": malformed header");
  FieldDecoders d;
  try {
    d.encoderId = h.at("encoder_id").get<std::string>();
    d.textDim = int(integer(h.at("text_dim"), "text_dim"));
    d.channels = uint32_t(integer(h.at("channels"), "channels"));
    auto c = h.at("center").get<std::vector<float>>();
    if (c.size() != 3) throw std::runtime_error("center must have 3 values");
    d.center = glm::vec3(c[0], c[1], c[2]);
    d.extent = h.at("extent").get<float>();
    const int K = int(integer(h.at("basis_rows"), "basis_rows"));
    auto rs = integers(h.at("relation_sizes"), "relation_sizes"), is = integers(h.at("instance_sizes"), "instance_sizes");
    if (d.textDim < 1 || d.textDim > 65536 || K < 1 || K > d.textDim || d.channels < 1 || d.channels > 256 || !(d.extent > 0))
      throw std::runtime_error("sizes out of range");
    const int Dp = h.contains("projection_dims") ? int(integer(h["projection_dims"], "projection_dims")) : 0;
    if (Dp < 0 || Dp > 4096) throw std::runtime_error("projection_dims out of range");
    if (rs.size() < 2 || rs.front() != 2 * int(d.channels) + 6 || rs.back() != (Dp > 0 ? Dp : K) || is.size() < 2 ||
        is.front() != int(d.channels))
      throw std::runtime_error("decoder sizes do not match the channels and the basis");
    auto checkSizes = [](const std::vector<int>& v, const char* what) {
      if (v.size() > 8) throw std::runtime_error(std::string(what) + ": more than 8 layers");
      for (int x : v)
        if (x < 1 || x > 65536) throw std::runtime_error(std::string(what) + " out of range");
    };
    checkSizes(rs, "relation_sizes");
    checkSizes(is, "instance_sizes");
    // Everything the header promises must be in the file before anything that large is allocated.
    auto mlpFloats = [](const std::vector<int>& v) {
      size_t n = 0;
      for (size_t l = 0; l + 1 < v.size(); ++l) n += size_t(v[l + 1]) * size_t(v[l]) + size_t(v[l + 1]);
      return n;
    };
    size_t promised = size_t(K) * size_t(d.textDim) + mlpFloats(rs) + mlpFloats(is);
    const int KsHeader = h.contains("semantic_basis_rows") ? int(integer(h["semantic_basis_rows"], "semantic_basis_rows")) : 0;
    if (KsHeader > 0 && h.contains("semantic_sizes")) {
      auto ss = integers(h.at("semantic_sizes"), "semantic_sizes");
      checkSizes(ss, "semantic_sizes");
      promised += size_t(KsHeader) * size_t(d.textDim) + mlpFloats(ss);
    }
    if (h.contains("vocabulary")) {
      d.vocabulary = h.at("vocabulary").get<std::vector<std::string>>();
      if (d.vocabulary.size() > 1000000) throw std::runtime_error("vocabulary out of range");
      promised += size_t(K) * d.vocabulary.size();
    }
    promised += size_t(K) * size_t(Dp);
    if (promised * 4 != b.size() - (m + 4 + hn))
      throw std::runtime_error("the header's sizes do not match the file's length (truncated or damaged)");
    d.relation = Mlp(rs, 0);
    d.instance = Mlp(is, 0);
    auto take = [&](float* dst, size_t n, const char* what) { in.into(dst, n, std::string("the ") + what); };
    Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> B(K, d.textDim);
    take(B.data(), size_t(B.size()), "basis");
    d.relationBasis = B;
    take(d.relation.params().data(), d.relation.params().size(), "relation decoder");
    take(d.instance.params().data(), d.instance.params().size(), "instance decoder");
    const int Ks = KsHeader;
    if (Ks > 0) {
      auto ss = integers(h.at("semantic_sizes"), "semantic_sizes");
      if (Ks > d.textDim || ss.size() < 2 || ss.front() != int(d.channels) || ss.back() != Ks)
        throw std::runtime_error("semantic decoder sizes do not match the channels and the basis");
      Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> S(Ks, d.textDim);
      take(S.data(), size_t(S.size()), "semantic basis");
      d.semanticBasis = S;
      d.semantic = Mlp(ss, 0);
      take(d.semantic.params().data(), d.semantic.params().size(), "semantic decoder");
    }
    if (!d.vocabulary.empty()) {
      d.vocabularyCoords.resize(K, Eigen::Index(d.vocabulary.size()));
      take(d.vocabularyCoords.data(), size_t(d.vocabularyCoords.size()), "vocabulary");
      if (!std::all_of(d.vocabularyCoords.data(), d.vocabularyCoords.data() + d.vocabularyCoords.size(),
                       [](float v) { return std::isfinite(v); }))
        throw std::runtime_error("the vocabulary holds a non-finite value");
    }
    if (Dp > 0) {
      d.projection.resize(K, Dp);
      take(d.projection.data(), size_t(d.projection.size()), "projection");
      if (!std::all_of(d.projection.data(), d.projection.data() + d.projection.size(), [](float v) { return std::isfinite(v); }))
        throw std::runtime_error("the projection holds a non-finite value");
    }
    in.finish("the decoders");
    auto finite = [](const float* p, size_t n) { return std::all_of(p, p + n, [](float v) { return std::isfinite(v); }); };
    if (!finite(d.relation.params().data(), d.relation.params().size()) ||
        !finite(d.instance.params().data(), d.instance.params().size()) ||
        !finite(d.relationBasis.data(), size_t(d.relationBasis.size())) ||
        (d.hasSemantic() && (!finite(d.semantic.params().data(), d.semantic.params().size()) ||
                             !finite(d.semanticBasis.data(), size_t(d.semanticBasis.size())))))
      throw std::runtime_error("a decoder holds a non-finite value");
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": header: " + e.what());
  } catch (const std::runtime_error& e) {
    const std::string w = e.what();
    throw std::runtime_error(w.rfind(path + ": ", 0) == 0 ? w : path + ": " + w);  // the reader's errors name it already
  }
  return d;
}

}  // namespace splatrel
