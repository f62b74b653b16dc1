#include "fields/supervision/text_encoder.h"

#include <nlohmann/json.hpp>

#include <cctype>
#include <cmath>
#include <set>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "engine/io/byte_io.h"
#include "engine/io/image_io.h"
#include "fields/supervision/http_client.h"
#include "fields/supervision/wordnet_encoder.h"

namespace splatrel {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

uint64_t fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

void normalize(std::vector<float>& v) {
  double n = 0;
  for (float x : v) n += double(x) * x;
  if (n > 0) {
    float inv = float(1.0 / std::sqrt(n));
    for (float& x : v) x *= inv;
  }
}

std::string hex64(uint64_t h) {
  char b[17];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

// Crude English stem: enough to put "stands", "standing" and "stand" on one feature.
std::string stem(const std::string& w) {
  for (const char* suf : {"ying", "ies"}) {  // lying, lies -> lie
    size_t n = std::strlen(suf);
    if (w.size() > n && w.compare(w.size() - n, n, suf) == 0) return w.substr(0, w.size() - n) + "ie";
  }
  for (const char* suf : {"ing", "ed", "es", "s"}) {
    size_t n = std::strlen(suf);
    if (w.size() > n + 2 && w.compare(w.size() - n, n, suf) == 0) return w.substr(0, w.size() - n);
  }
  return w;
}

}  // namespace

float cosineSimilarity(const std::vector<float>& a, const std::vector<float>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) ab += double(a[i]) * b[i], aa += double(a[i]) * a[i], bb += double(b[i]) * b[i];
  return aa > 0 && bb > 0 ? float(ab / std::sqrt(aa * bb)) : 0.0f;
}

float TextEncoder::similarity(const std::string& a, const std::string& b) {
  const auto v = encode({a, b});
  return cosineSimilarity(v.at(0), v.at(1));
}

// ---- hash ---------------------------------------------------------------------------------------

HashTextEncoder::HashTextEncoder(int dim, int version) : dim_(dim), version_(version) {
  if (dim < 8) throw std::runtime_error("hash text encoder: dimension must be at least 8");
  if (version != 1 && version != 2) throw std::runtime_error("hash text encoder: version must be 1 or 2");
}

std::string HashTextEncoder::id() const { return "hash-v" + std::to_string(version_) + "-" + std::to_string(dim_); }

namespace {
// Words that relate content words rather than name anything: prepositions, articles, copulas, conjunctions.
bool functionWord(const std::string& w) {
  static const std::set<std::string> words = {"a",    "an",   "the",  "on",   "in",    "at",  "to",  "of",   "by",
                                              "than", "as",   "is",   "are",  "be",    "and", "or",  "with", "from",
                                              "for",  "into", "onto", "over", "under", "up",  "its", "it"};
  return words.count(w) > 0;
}
}  // namespace

std::vector<std::vector<float>> HashTextEncoder::encode(const std::vector<std::string>& texts) {
  std::vector<std::vector<float>> out;
  for (const std::string& t : texts) {
    std::vector<std::string> words;
    std::string cur;
    for (char c : t + " ") {
      if (std::isalnum(static_cast<unsigned char>(c))) cur += char(std::tolower(static_cast<unsigned char>(c)));
      else if (!cur.empty()) words.push_back(cur), cur.clear();
    }
    std::vector<float> v(size_t(dim_), 0.0f);
    auto add = [&](const std::string& feature, float w) {
      uint64_t h = fnv1a(feature);
      v[size_t(h % uint64_t(dim_))] += (h >> 63) ? -w : w;
    };
    auto weight = [&](const std::string& w) { return version_ >= 2 && functionWord(w) ? 0.2f : 1.0f; };
    for (size_t i = 0; i < words.size(); ++i) {
      const std::string& w = words[i];
      const float ww = weight(w);
      add("w:" + w, ww);
      const std::string st = stem(w);
      add("s:" + st, ww);
      if (i + 1 < words.size()) add("b:" + st + " " + stem(words[i + 1]), 0.5f * std::max(ww, weight(words[i + 1])));
      const std::string padded = "^" + st + "$";  // trigrams of the stem: inflections do not pull phrases together
      const float triW = ww / std::sqrt(float(std::max<size_t>(1, padded.size() - 2)));
      for (size_t k = 0; k + 3 <= padded.size(); ++k) add("c:" + padded.substr(k, 3), triW);
    }
    normalize(v);
    out.push_back(std::move(v));
  }
  return out;
}

// ---- table --------------------------------------------------------------------------------------

TableTextEncoder::TableTextEncoder(const std::string& path) : path_(path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open the embedding table");
  std::string line;
  size_t lineNo = 0;
  uint64_t h = 1469598103934665603ull;
  while (std::getline(f, line)) {
    ++lineNo;
    for (unsigned char c : line) h = (h ^ c) * 1099511628211ull;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    json j = json::parse(line, nullptr, false);
    const std::string where = path + ":" + std::to_string(lineNo);
    if (j.is_discarded() || !j.is_object()) throw std::runtime_error(where + ": not a JSON object");
    if (!j.contains("text") || !j["text"].is_string()) throw std::runtime_error(where + ": field 'text' missing or not a string");
    if (!j.contains("embedding") || !j["embedding"].is_array() || j["embedding"].empty())
      throw std::runtime_error(where + ": field 'embedding' missing or not a list of numbers");
    std::vector<float> v;
    for (const auto& x : j["embedding"]) {
      if (!x.is_number() || !std::isfinite(x.get<double>()))
        throw std::runtime_error(where + ": field 'embedding' holds a non-finite or non-number entry");
      v.push_back(x.get<float>());
    }
    if (dim_ == 0) dim_ = int(v.size());
    if (int(v.size()) != dim_)
      throw std::runtime_error(where + ": field 'embedding' has " + std::to_string(v.size()) + " entries, the table's first has " +
                               std::to_string(dim_));
    normalize(v);
    table_[j["text"].get<std::string>()] = std::move(v);
  }
  if (table_.empty()) throw std::runtime_error(path + ": the embedding table is empty");
  id_ = "table:" + hex64(h);
}

std::vector<std::vector<float>> TableTextEncoder::encode(const std::vector<std::string>& texts) {
  std::vector<std::vector<float>> out;
  for (const auto& t : texts) {
    auto it = table_.find(t);
    if (it == table_.end()) throw std::runtime_error(path_ + ": no embedding for the phrase \"" + t + "\" (add it to the table)");
    out.push_back(it->second);
  }
  return out;
}

// ---- http ---------------------------------------------------------------------------------------

HttpTextEncoder::HttpTextEncoder(const std::string& url, const std::string& model, double backoffSeconds, std::string apiKey)
    : url_(url), model_(model), backoff_(backoffSeconds), apiKey_(std::move(apiKey)) {}

std::vector<std::vector<float>> HttpTextEncoder::encode(const std::vector<std::string>& texts) {
  std::vector<std::vector<float>> out;
  const auto headers = bearerHeader(apiKey_);
  for (size_t a = 0; a < texts.size(); a += 64) {
    std::vector<std::string> batch(texts.begin() + a, texts.begin() + std::min(texts.size(), a + 64));
    json req{{"model", model_}, {"input", batch}};
    HttpResponse r = httpPostJsonWithRetry(url_, req.dump(), headers, 60.0, 4, backoff_);
    if (!r.ok())
      throw std::runtime_error(
          url_ + ": embeddings request failed: " + (r.status ? "HTTP " + std::to_string(r.status) + " " + r.body.substr(0, 200) : r.error));
    json j = json::parse(r.body, nullptr, false);
    if (j.is_discarded() || !j.contains("data") || !j["data"].is_array() || j["data"].size() != batch.size())
      throw std::runtime_error(url_ + ": embeddings reply: field 'data' missing or not one entry per input");
    std::vector<std::vector<float>> got(batch.size());
    for (size_t i = 0; i < j["data"].size(); ++i) {
      const json& d = j["data"][i];
      size_t idx = d.contains("index") && d["index"].is_number_integer() ? d["index"].get<size_t>() : i;
      if (idx >= batch.size() || !d.contains("embedding") || !d["embedding"].is_array())
        throw std::runtime_error(url_ + ": embeddings reply: data[" + std::to_string(i) + "] has no 'embedding' list or a bad 'index'");
      std::vector<float> v;
      for (const auto& x : d["embedding"]) {
        if (!x.is_number())
          throw std::runtime_error(url_ + ": embeddings reply: data[" + std::to_string(i) + "].embedding holds a non-number");
        v.push_back(x.get<float>());
      }
      if (dim_ == 0) dim_ = int(v.size());
      if (int(v.size()) != dim_) throw std::runtime_error(url_ + ": embeddings reply: vectors of different lengths");
      normalize(v);
      got[idx] = std::move(v);
    }
    for (auto& v : got) out.push_back(std::move(v));
  }
  return out;
}

// ---- cache --------------------------------------------------------------------------------------

CachedTextEncoder::CachedTextEncoder(std::unique_ptr<TextEncoder> inner, const std::string& cacheDir) : inner_(std::move(inner)) {
  fs::create_directories(cacheDir);
  file_ = (fs::path(cacheDir) / (hex64(fnv1a(inner_->id())) + ".emb")).string();
  load();
}

// File: "splatrel-emb 1\n" then records [u32 text bytes][text][u32 dim][dim float32].
void CachedTextEncoder::load() {
  if (!fs::exists(file_)) return;
  std::string b = readFileBytes(file_);
  const std::string magic = "splatrel-emb 1\n";
  if (b.compare(0, magic.size(), magic) != 0) throw std::runtime_error(file_ + ": not an embedding cache (delete it)");
  ByteReader in(b, file_ + " (an embedding cache: delete it to rebuild)", magic.size());
  while (!in.atEnd()) {
    std::string text = in.bytes(in.scalar<uint32_t>("a phrase's length"), "a phrase");
    cache_[text] = in.array<float>(in.scalar<uint32_t>("an embedding's size"), "an embedding");
  }
}

void CachedTextEncoder::save() const {
  std::vector<const std::string*> keys;
  for (const auto& kv : cache_) keys.push_back(&kv.first);
  std::sort(keys.begin(), keys.end(), [](auto* a, auto* b) { return *a < *b; });  // same cache, same bytes
  std::string out = "splatrel-emb 1\n";
  for (const std::string* k : keys) {
    const auto& v = cache_.at(*k);
    uint32_t n = uint32_t(k->size()), d = uint32_t(v.size());
    out.append(reinterpret_cast<const char*>(&n), 4);
    out += *k;
    out.append(reinterpret_cast<const char*>(&d), 4);
    out.append(reinterpret_cast<const char*>(v.data()), size_t(d) * 4);
  }
  writeFileAtomic(file_, out);
}

std::vector<std::vector<float>> CachedTextEncoder::encode(const std::vector<std::string>& texts) {
  std::vector<std::string> missing;
  for (const auto& t : texts)
    if (!cache_.count(t) && std::find(missing.begin(), missing.end(), t) == missing.end()) missing.push_back(t);
  if (!missing.empty()) {
    auto vs = inner_->encode(missing);
    for (size_t i = 0; i < missing.size(); ++i) cache_[missing[i]] = vs[i];
    misses_ += missing.size();
    save();
  }
  std::vector<std::vector<float>> out;
  for (const auto& t : texts) out.push_back(cache_.at(t));
  return out;
}

std::unique_ptr<TextEncoder> makeTextEncoder(const std::string& spec, const std::string& model, const std::string& apiKey) {
  if (spec == "hash" || spec == "hash-v2") return std::make_unique<HashTextEncoder>(512, 2);
  if (spec == "hash-v1") return std::make_unique<HashTextEncoder>(512, 1);
  if (spec == "wordnet") return std::make_unique<WordNetTextEncoder>();
  if (spec.rfind("wordnet:", 0) == 0) return std::make_unique<WordNetTextEncoder>(spec.substr(8));
  if (spec.rfind("table:", 0) == 0) return std::make_unique<TableTextEncoder>(spec.substr(6));
  if (spec.rfind("http:", 0) == 0 || spec.rfind("https:", 0) == 0) {
    std::string url = spec.rfind("http:", 0) == 0 && spec.rfind("http://", 0) != 0 ? spec.substr(5) : spec;
    return std::make_unique<HttpTextEncoder>(url, model, 1.0, apiKey);
  }
  throw std::runtime_error("--text-encoder: expected hash (or hash-v1), wordnet[:DIR], table:FILE or http:URL, got '" + spec + "'");
}

}  // namespace splatrel
