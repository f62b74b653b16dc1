#pragma once
// A small HTTP/1.1 server for `splatrel serve`: one poll() loop owns every connection (idle ones cost a descriptor,
// not a thread), a few workers run the handler, and every phase of a request has a deadline and a size bound
// (docs/viewer.md, "Threat model and limits"). Files are streamed from an open descriptor, one byte range at most.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace splatrel {

struct HttpLimits {
  size_t maxHeadBytes = 16 * 1024;  // request line + headers
  int maxHeaders = 64;
  size_t maxBodyBytes = 256 * 1024;    // bodies are small JSON objects
  int idleMs = 5000;                   // a connection with no request in progress (after accept or a response)
  int headMs = 3000;                   // from a request's first byte to its blank line
  int bodyMs = 5000;                   // from the head to the last byte of the body
  int writeStallMs = 10000;            // a client that reads nothing of its answer for this long is dropped
  int responseMs = 60000;              // and one that takes longer than this for a whole answer
  size_t maxQueuedBytes = 256u << 20;  // answers held for slow readers in all; above it new answers are 503
  int maxConnections = 512;            // open at once; at the cap the longest-idle (else the slowest-writing) one
                                       // is closed for a new one
  int workers = 4;
  int maxRequestsPerConnection = 100;
};

struct HttpRequest {
  std::string method, target;                                // as sent
  std::string path;                                          // target before '?', percent-decoded (valid UTF-8, no NUL)
  std::string query;                                         // after '?', as sent
  int versionMinor = 1;                                      // HTTP/1.x
  std::vector<std::pair<std::string, std::string>> headers;  // names lower-cased, values trimmed
  std::string body;
  std::string peer;  // the client's address
  // The first header of that (lower-case) name, or nullptr.
  const std::string* header(std::string_view name) const;
};

struct HttpResponse {
  int status = 200;
  std::string contentType;
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  // A file body instead of `body`: streamed from this descriptor (the response owns and closes it), its size from
  // fstat; a single Range of the request is honoured on it.
  int fileFd = -1;
  ~HttpResponse();
  HttpResponse() = default;
  HttpResponse(const HttpResponse&) = delete;
  HttpResponse& operator=(const HttpResponse&) = delete;
  HttpResponse(HttpResponse&& o) noexcept;
  HttpResponse& operator=(HttpResponse&& o) noexcept;
};

// Parses a request head (request line and header lines up to and including the blank line). Returns 0 when it is
// well-formed, else the status to answer (400, 414, 431, 501, 505) with `error` saying why.
int parseRequestHead(std::string_view head, const HttpLimits& limits, HttpRequest& req, std::string& error);

// The single byte range of a Range header over a body of `size` bytes. Returns 200 when there is none (or it is
// not a bytes range), 206 with [first, last] set, or 416 (several ranges, or none satisfiable).
int parseByteRange(const std::string* rangeHeader, uint64_t size, uint64_t& first, uint64_t& last);

namespace http_detail {
long long parseDigits(std::string_view s);  // digits only, at most 18 (no sign, no spaces): the value, or -1
std::string lowerCase(std::string s);
}  // namespace http_detail

// JSON error bodies ({"error", "status"}) safe for any bytes in the message.
std::string httpErrorJson(int status, const std::string& message);

class HttpServer {
 public:
  // Runs on a worker thread for every request that passed the transport's checks (and `guard`, if set).
  using Handler = std::function<void(const HttpRequest&, HttpResponse&)>;
  // Runs on the loop thread as soon as a request's head is parsed, before its body is read: return true to answer
  // with `res` (and close the connection) without reading the body or calling the handler.
  using Guard = std::function<bool(const HttpRequest&, HttpResponse&)>;

  HttpServer(Handler handler, Guard guard, HttpLimits limits = {});
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  // Binds host:port (port 0: any free port) with SO_REUSEADDR only, so a port in use is an error naming it.
  // Returns the port bound. Throws std::runtime_error.
  int bind(const std::string& host, int port);
  // Serves until stop(). Returns when every connection is closed and the workers have joined.
  void run();
  // Async-signal-safe: wakes the loop, which stops.
  void stop();

  // Counters for tests and logs.
  struct Stats {
    uint64_t accepted = 0, requests = 0, evictedIdle = 0, timedOut = 0, refusedEarly = 0;
    int open = 0, peakOpen = 0;
  };
  Stats stats() const;

 private:
  int bindOnce(const std::string& host, int port);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace splatrel
