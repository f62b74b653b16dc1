#pragma once
// Text encoders behind one interface: the offline hash encoder, a table file, an HTTP embedding endpoint, a disk
// cache.
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace splatrel {

// Turns phrases (predicates, class names) into L2-normalized vectors; one interface for every backend.
class TextEncoder {
 public:
  virtual ~TextEncoder() = default;
  // Names the encoder and its configuration; the embedding cache is keyed by it.
  virtual std::string id() const = 0;
  // Vector length.
  virtual int dim() const = 0;
  // One unit vector per text (a zero vector only for texts without a letter or digit, where a backend allows it).
  virtual std::vector<std::vector<float>> encode(const std::vector<std::string>& texts) = 0;
  // How alike two phrases are for class matching (class_match.h): the cosine of their vectors, unless a backend
  // knows better (wordnet compares the nouns' senses pair by pair).
  virtual float similarity(const std::string& a, const std::string& b);
};

// `hash`: the built-in offline default. Deterministic 512-d signed feature hashing of words, crude stems,
// stem bigrams and the stems' character trigrams. Lexical, not semantic: "stands on" is near "standing on" because they
// share letters, while "on top of" is not (docs/formats.md).
// Version 2 (the default, "hash") gives English function words ("on", "than", "to", ...) a fifth of a content word's
// weight: in version 1 ("hash-v1", still read for stores built with it) "higher than" and "bigger than" shared half
// their features through "than", so a field's answer for one lit the other's objects too (docs/fields.md).
class HashTextEncoder : public TextEncoder {
 public:
  explicit HashTextEncoder(int dim = 512, int version = 2);
  std::string id() const override;
  int dim() const override { return dim_; }
  std::vector<std::vector<float>> encode(const std::vector<std::string>& texts) override;

 private:
  int dim_, version_;
};

// `table:FILE`: phrase -> vector from a JSON-lines file {"text": "...", "embedding": [...]} (tools/ has a script
// that writes one with jina-embeddings-v3). Unknown phrases are an error naming the file and the phrase.
class TableTextEncoder : public TextEncoder {
 public:
  explicit TableTextEncoder(const std::string& path);
  std::string id() const override { return id_; }
  int dim() const override { return dim_; }
  std::vector<std::vector<float>> encode(const std::vector<std::string>& texts) override;

 private:
  std::string path_, id_;
  int dim_ = 0;
  std::unordered_map<std::string, std::vector<float>> table_;
};

// `http:URL`: an OpenAI-compatible /v1/embeddings endpoint ({"model", "input": [...]} -> {"data": [{"embedding",
// "index"}]}); `apiKey` sent as a bearer token when set. Batches of 64, retries with backoff.
class HttpTextEncoder : public TextEncoder {
 public:
  HttpTextEncoder(const std::string& url, const std::string& model, double backoffSeconds = 1.0, std::string apiKey = {});
  std::string id() const override { return "http:" + url_ + "#" + model_; }
  int dim() const override { return dim_; }
  std::vector<std::vector<float>> encode(const std::vector<std::string>& texts) override;

 private:
  std::string url_, model_;
  double backoff_;
  std::string apiKey_;
  int dim_ = 0;
};

// Wraps an encoder with an on-disk cache keyed by (encoder id, text): DIR/<id hash>.emb, rewritten atomically.
class CachedTextEncoder : public TextEncoder {
 public:
  CachedTextEncoder(std::unique_ptr<TextEncoder> inner, const std::string& cacheDir);
  std::string id() const override { return inner_->id(); }
  int dim() const override { return inner_->dim(); }
  std::vector<std::vector<float>> encode(const std::vector<std::string>& texts) override;
  float similarity(const std::string& a, const std::string& b) override { return inner_->similarity(a, b); }
  // How many texts the inner encoder was asked for (cache misses), for tests and logs.
  size_t misses() const { return misses_; }

 private:
  void load();
  void save() const;
  std::unique_ptr<TextEncoder> inner_;
  std::string file_;
  std::unordered_map<std::string, std::vector<float>> cache_;
  size_t misses_ = 0;
};

// Builds an encoder from a `--text-encoder` spec: hash | wordnet[:DIR] (fields/supervision/wordnet_encoder.h) |
// table:FILE | http:URL (model and key for http only).
std::unique_ptr<TextEncoder> makeTextEncoder(const std::string& spec, const std::string& model = "jina-embeddings-v3",
                                             const std::string& apiKey = {});

// Cosine similarity of two vectors of equal length (0 when either is zero).
float cosineSimilarity(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace splatrel
