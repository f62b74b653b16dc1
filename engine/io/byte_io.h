#pragma once
// Bounded reading and writing of binary data (splatrel's own formats: checkpoints and their sections, optimizer and
// module state, the formats the upper layers keep; and the bodies of the files users bring: PLY, COLMAP): every read
// checks what is left before it copies or allocates, and every error names the file, the field and the byte offset.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace splatrel {

class ByteReader {
 public:
  // Reads bytes[begin, end) (end clamped to the size); `where` names the file in errors.
  ByteReader(const std::string& bytes, std::string where, size_t begin = 0, size_t end = std::numeric_limits<size_t>::max())
      : b_(bytes), where_(std::move(where)), at_(std::min(begin, bytes.size())), end_(std::min(end, bytes.size())) {}

  const std::string& where() const { return where_; }
  size_t offset() const { return at_; }
  size_t remaining() const { return end_ - at_; }
  bool atEnd() const { return at_ >= end_; }

  // "WHERE: WHY (byte N)".
  [[noreturn]] void fail(const std::string& why) const {
    throw std::runtime_error(where_ + ": " + why + " (byte " + std::to_string(at_) + ")");
  }

  // n bytes into dst.
  void read(void* dst, size_t n, const std::string& field) {
    need(n, field);
    if (n) std::memcpy(dst, b_.data() + at_, n);
    at_ += n;
  }
  template <class T>
  T scalar(const std::string& field) {
    static_assert(std::is_trivially_copyable_v<T>);
    T v;
    read(&v, sizeof v, field);
    return v;
  }
  // n values of T, checked against what is left before anything is allocated.
  template <class T>
  std::vector<T> array(uint64_t n, const std::string& field) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (n > remaining() / sizeof(T))
      fail("truncated in " + field + " (" + std::to_string(n) + " values claimed, room for " + std::to_string(remaining() / sizeof(T)) +
           ")");
    std::vector<T> v(static_cast<size_t>(n));
    read(v.data(), size_t(n) * sizeof(T), field);
    return v;
  }
  // Into an existing buffer of n values.
  template <class T>
  void into(T* dst, uint64_t n, const std::string& field) {
    static_assert(std::is_trivially_copyable_v<T>);
    if (n > remaining() / sizeof(T)) fail("truncated in " + field);
    read(dst, size_t(n) * sizeof(T), field);
  }
  std::string bytes(uint64_t n, const std::string& field) {
    need(n, field);
    std::string s = b_.substr(at_, size_t(n));
    at_ += size_t(n);
    return s;
  }
  // The next n bytes in place (valid while the reader's bytes live): a row a reader picks fields from.
  const char* view(uint64_t n, const std::string& field) {
    need(n, field);
    const char* p = b_.data() + at_;
    at_ += size_t(n);
    return p;
  }
  // Steps over n bytes (a field the reader does not keep).
  void skip(uint64_t n, const std::string& field) {
    need(n, field);
    at_ += size_t(n);
  }
  // The next bytes are `magic` (n bytes), else fail(`otherwise`).
  void expect(const char* magic, size_t n, const std::string& otherwise) {
    if (n > remaining() || std::memcmp(b_.data() + at_, magic, n) != 0) fail(otherwise);
    at_ += n;
  }
  // Fails unless every byte was read.
  void finish(const std::string& what) const {
    if (!atEnd()) fail(std::to_string(remaining()) + " bytes follow " + what);
  }

 private:
  // n more bytes are there for `field`, else fail naming it.
  void need(uint64_t n, const std::string& field) const {
    if (n > remaining())
      fail("truncated in " + field + " (" + std::to_string(n) + " bytes needed, " + std::to_string(remaining()) + " left)");
  }
  const std::string& b_;
  std::string where_;
  size_t at_, end_;
};

class ByteWriter {
 public:
  explicit ByteWriter(std::string& out) : out_(out) {}
  void raw(const void* p, size_t n) { out_.append(static_cast<const char*>(p), n); }
  template <class T>
  void scalar(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    raw(&v, sizeof v);
  }
  template <class T>
  void array(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    raw(v.data(), v.size() * sizeof(T));
  }

 private:
  std::string& out_;
};

}  // namespace splatrel
