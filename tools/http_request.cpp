// The request side of the viewer's HTTP server: the head parser, the byte-range rule, error bodies.
#include "tools/http_server.h"

#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <cstring>

namespace splatrel {

const std::string* HttpRequest::header(std::string_view name) const {
  for (const auto& [k, v] : headers)
    if (k == name) return &v;
  return nullptr;
}

HttpResponse::~HttpResponse() {
  if (fileFd >= 0) ::close(fileFd);
}
HttpResponse::HttpResponse(HttpResponse&& o) noexcept
    : status(o.status), contentType(std::move(o.contentType)), body(std::move(o.body)), headers(std::move(o.headers)), fileFd(o.fileFd) {
  o.fileFd = -1;
}
HttpResponse& HttpResponse::operator=(HttpResponse&& o) noexcept {
  if (this != &o) {
    if (fileFd >= 0) ::close(fileFd);
    status = o.status, contentType = std::move(o.contentType), body = std::move(o.body), headers = std::move(o.headers), fileFd = o.fileFd;
    o.fileFd = -1;
  }
  return *this;
}

std::string httpErrorJson(int status, const std::string& message) {
  return nlohmann::json{{"error", message}, {"status", status}}.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace {

bool isTokenChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
         (c != '\0' && std::strchr("!#$%&'*+-.^_`|~", c) != nullptr);
}

bool validUtf8(std::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    const unsigned char c = (unsigned char)s[i];
    int n = c < 0x80 ? 0 : (c >> 5) == 0x6 ? 1 : (c >> 4) == 0xE ? 2 : (c >> 3) == 0x1E ? 3 : -1;
    if (n < 0 || (n == 1 && c < 0xC2) || i + size_t(n) >= s.size() + (n == 0 ? 1 : 0)) return false;
    uint32_t cp = n == 0 ? c : c & (0x3F >> n);
    for (int k = 1; k <= n; ++k) {
      const unsigned char d = (unsigned char)s[i + size_t(k)];
      if ((d >> 6) != 0x2) return false;
      cp = (cp << 6) | (d & 0x3F);
    }
    if ((n == 2 && cp < 0x800) || (n == 3 && (cp < 0x10000 || cp > 0x10FFFF)) || (cp >= 0xD800 && cp <= 0xDFFF)) return false;
    i += size_t(n) + 1;
  }
  return true;
}

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

long long http_detail::parseDigits(std::string_view s) {
  if (s.empty() || s.size() > 18) return -1;
  long long v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return -1;
    v = v * 10 + (c - '0');
  }
  return v;
}

std::string http_detail::lowerCase(std::string s) {
  for (auto& c : s) c = char(std::tolower((unsigned char)c));
  return s;
}

int parseRequestHead(std::string_view head, const HttpLimits& limits, HttpRequest& req, std::string& error) {
  if (head.size() > limits.maxHeadBytes + 4)
    return error = "the request head is larger than " + std::to_string(limits.maxHeadBytes) + " bytes", 431;
  std::vector<std::string_view> lines;
  size_t pos = 0;
  while (pos < head.size()) {
    size_t nl = head.find('\n', pos);
    if (nl == std::string_view::npos) nl = head.size();
    std::string_view line = head.substr(pos, nl - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) break;  // the blank line ends the head
    lines.push_back(line);
    pos = nl + 1;
  }
  if (lines.empty()) return error = "empty request", 400;
  // Request line: METHOD SP target SP HTTP/1.x
  const std::string_view rl = lines[0];
  const size_t s1 = rl.find(' '), s2 = s1 == std::string_view::npos ? s1 : rl.find(' ', s1 + 1);
  if (s1 == std::string_view::npos || s2 == std::string_view::npos || rl.find(' ', s2 + 1) != std::string_view::npos)
    return error = "malformed request line", 400;
  const std::string_view method = rl.substr(0, s1), target = rl.substr(s1 + 1, s2 - s1 - 1), version = rl.substr(s2 + 1);
  if (method.empty() || method.size() > 16 || !std::all_of(method.begin(), method.end(), [](char c) { return c >= 'A' && c <= 'Z'; }))
    return error = "malformed request method", 400;
  if (version.size() != 8 || version.substr(0, 5) != "HTTP/" || version[6] != '.' || !std::isdigit((unsigned char)version[5]) ||
      !std::isdigit((unsigned char)version[7]))
    return error = "malformed HTTP version", 400;
  if (version[5] != '1') return error = "only HTTP/1.0 and HTTP/1.1 are served", 505;
  req.versionMinor = version[7] - '0';
  if (target.size() > 4096) return error = "the request target is longer than 4096 bytes", 414;
  if (target.empty() || target[0] != '/') return error = "the request target must be a path starting with '/'", 400;
  for (char c : target)
    if ((unsigned char)c <= 0x20 || (unsigned char)c >= 0x7F) return error = "the request target has a control or non-ASCII byte", 400;
  req.method = std::string(method);
  req.target = std::string(target);
  const size_t q = target.find('?');
  const std::string_view rawPath = target.substr(0, q);
  req.query = q == std::string_view::npos ? "" : std::string(target.substr(q + 1));
  req.path.clear();
  for (size_t i = 0; i < rawPath.size(); ++i) {
    if (rawPath[i] != '%') {
      req.path += rawPath[i];
      continue;
    }
    const int hi = i + 2 < rawPath.size() ? hexValue(rawPath[i + 1]) : -1, lo = hi >= 0 ? hexValue(rawPath[i + 2]) : -1;
    if (hi < 0 || lo < 0) return error = "malformed percent-encoding in the path", 400;
    const char c = char(hi * 16 + lo);
    if (c == '\0') return error = "the path has a NUL byte", 400;
    req.path += c;
    i += 2;
  }
  if (!validUtf8(req.path)) return error = "the path is not valid UTF-8", 400;
  // Header lines.
  if (int(lines.size()) - 1 > limits.maxHeaders) return error = "more than " + std::to_string(limits.maxHeaders) + " header lines", 431;
  req.headers.clear();
  for (size_t k = 1; k < lines.size(); ++k) {
    const std::string_view l = lines[k];
    if (l[0] == ' ' || l[0] == '\t') return error = "folded header lines are not accepted", 400;
    const size_t colon = l.find(':');
    if (colon == std::string_view::npos || colon == 0) return error = "malformed header line", 400;
    const std::string_view name = l.substr(0, colon);
    if (!std::all_of(name.begin(), name.end(), isTokenChar)) return error = "malformed header name", 400;
    std::string_view value = l.substr(colon + 1);
    while (!value.empty() && (value.front() == ' ' || value.front() == '\t')) value.remove_prefix(1);
    while (!value.empty() && (value.back() == ' ' || value.back() == '\t')) value.remove_suffix(1);
    for (char c : value)
      if (((unsigned char)c < 0x20 && c != '\t') || c == 0x7F) return error = "a control byte in header " + std::string(name), 400;
    req.headers.emplace_back(http_detail::lowerCase(std::string(name)), std::string(value));
  }
  int hosts = 0;
  const std::string* length = nullptr;
  for (const auto& [k, v] : req.headers) {
    if (k == "host") ++hosts;
    if (k == "content-length") {
      if (length && *length != v) return error = "conflicting Content-Length headers", 400;
      if (http_detail::parseDigits(v) < 0) return error = "Content-Length is not a number", 400;
      length = &v;
    }
  }
  if (hosts > 1) return error = "more than one Host header", 400;
  if (hosts == 0 && req.versionMinor >= 1) return error = "HTTP/1.1 requires a Host header", 400;
  return 0;
}

int parseByteRange(const std::string* rangeHeader, uint64_t size, uint64_t& first, uint64_t& last) {
  if (!rangeHeader) return 200;
  std::string_view r = *rangeHeader;
  if (r.substr(0, 6) != "bytes=") return 200;  // another unit: ignored, as RFC 9110 allows
  r.remove_prefix(6);
  if (r.find(',') != std::string_view::npos) return 416;
  const size_t dash = r.find('-');
  if (dash == std::string_view::npos) return 416;
  const std::string_view a = r.substr(0, dash), b = r.substr(dash + 1);
  if (a.empty()) {  // suffix: the last N bytes
    const long long n = http_detail::parseDigits(b);
    if (n <= 0 || size == 0) return 416;
    first = size - std::min<uint64_t>(size, uint64_t(n));
    last = size - 1;
    return 206;
  }
  const long long f = http_detail::parseDigits(a), l = b.empty() ? (long long)size - 1 : http_detail::parseDigits(b);
  if (f < 0 || l < 0 || l < f || uint64_t(f) >= size) return 416;
  first = uint64_t(f);
  last = std::min<uint64_t>(uint64_t(l), size - 1);
  return 206;
}

}  // namespace splatrel
