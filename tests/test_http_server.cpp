// The viewer's HTTP server (tools/http_server.h) under hostile clients, in-process on loopback: the head parser and
// the byte-range rule alone, then a live server: multi-range, chunked and length-less bodies refused before they are
// read, header floods, slow and idle connections that must not starve a normal client, a port in use.
#include <catch2/catch.hpp>

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/raw_http.h"
#include "tests/temp_dir.h"
#include "tools/http_server.h"

using splatrel::HttpLimits;
using splatrel::HttpRequest;
using splatrel::HttpResponse;
using splatrel::HttpServer;
using Clock = std::chrono::steady_clock;
using namespace splatrel::test::rawhttp;

namespace {
int parse(const std::string& head, HttpRequest& req, std::string& error, HttpLimits limits = {}) {
  return splatrel::parseRequestHead(head, limits, req, error);
}

// A live server in a thread: /hello answers text, /file streams a 64 KiB file, /echo echoes the body.
struct LiveServer {
  std::string filePath;
  std::atomic<int> bodiesSeen{0};
  std::unique_ptr<HttpServer> server;
  int port = 0;
  std::thread thread;
  explicit LiveServer(const std::string& file, HttpLimits limits = {}) : filePath(file) {
    server = std::make_unique<HttpServer>(
        [this](const HttpRequest& req, HttpResponse& res) {
          if (req.path == "/hello") res.contentType = "text/plain", res.body = "hello";
          else if (req.path == "/file") res.fileFd = ::open(filePath.c_str(), O_RDONLY | O_CLOEXEC);
          else if (req.path == "/echo") res.body = req.body, bodiesSeen++;
          else res.status = 404, res.body = splatrel::httpErrorJson(404, "no route " + req.path);
        },
        nullptr, limits);
    port = server->bind("127.0.0.1", 0);
    thread = std::thread([this] { server->run(); });
  }
  ~LiveServer() {
    server->stop();
    thread.join();
  }
};

std::string writeTestFile(const std::string& dir) {
  const std::string p = dir + "/data.bin";
  std::ofstream out(p, std::ios::binary);
  for (int k = 0; k < 65536; ++k) out.put(char(k * 7 % 251));
  return p;
}
}  // namespace

TEST_CASE("http: the head parser accepts well-formed requests and names what is wrong with the rest", "[http]") {
  HttpRequest req;
  std::string error;
  REQUIRE(parse("GET /run/a%20b.json?x=1 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nX-Thing:  padded  \r\n\r\n", req, error) == 0);
  CHECK(req.method == "GET");
  CHECK(req.path == "/run/a b.json");
  CHECK(req.query == "x=1");
  REQUIRE(req.header("x-thing"));
  CHECK(*req.header("x-thing") == "padded");
  CHECK(parse("GET / HTTP/1.0\n\n", req, error) == 0);  // HTTP/1.0 needs no Host; bare LF lines
  CHECK(req.versionMinor == 0);
  struct Bad {
    std::string head;
    int status;
    std::string says;
  };
  const std::string longName(5000, 'a');
  std::string manyHeaders = "GET / HTTP/1.1\r\nHost: x\r\n";
  for (int k = 0; k < 80; ++k) manyHeaders += "X-" + std::to_string(k) + ": 1\r\n";
  const std::vector<Bad> bad = {
      {"GET /\r\n\r\n", 400, "request line"},
      {"GET  / HTTP/1.1\r\nHost: x\r\n\r\n", 400, "request line"},
      {"get / HTTP/1.1\r\nHost: x\r\n\r\n", 400, "method"},
      {"GET / HTTP/2.0\r\nHost: x\r\n\r\n", 505, "HTTP/1.0"},
      {"GET / HTTX/1.1\r\nHost: x\r\n\r\n", 400, "version"},
      {"GET http://evil/ HTTP/1.1\r\nHost: x\r\n\r\n", 400, "starting with '/'"},
      {"GET /" + longName + " HTTP/1.1\r\nHost: x\r\n\r\n", 414, "4096"},
      {"GET /%ff.json HTTP/1.1\r\nHost: x\r\n\r\n", 400, "UTF-8"},
      {"GET /%zz HTTP/1.1\r\nHost: x\r\n\r\n", 400, "percent"},
      {"GET /a%00b HTTP/1.1\r\nHost: x\r\n\r\n", 400, "NUL"},
      {"GET / HTTP/1.1\r\n\r\n", 400, "Host"},
      {"GET / HTTP/1.1\r\nHost: x\r\nHost: y\r\n\r\n", 400, "one Host"},
      {"GET / HTTP/1.1\r\nHost: x\r\n folded\r\n\r\n", 400, "folded"},
      {"GET / HTTP/1.1\r\nHost: x\r\nBad Name: 1\r\n\r\n", 400, "header name"},
      {"GET / HTTP/1.1\r\nHost: x\r\nNoColon\r\n\r\n", 400, "header line"},
      {std::string("GET / HTTP/1.1\r\nHost: x\r\nA\0B: 1\r\n\r\n", 35), 400, "header name"},
      {std::string("GET / HTTP/1.1\r\nHost: x\r\nA: \0\r\n\r\n", 33), 400, "control byte"},
      {"POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 1e3\r\n\r\n", 400, "not a number"},
      {"POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 6\r\n\r\n", 400, "conflicting"},
      {"POST / HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n", 400, "not a number"},
      {manyHeaders + "\r\n", 431, "header lines"},
  };
  for (const auto& b : bad) {
    HttpRequest r;
    std::string e;
    INFO(b.head.substr(0, 80));
    CHECK(parse(b.head, r, e) == b.status);
    CHECK(e.find(b.says) != std::string::npos);
  }
  // Error bodies are JSON whatever bytes the message holds.
  CHECK(splatrel::httpErrorJson(400, std::string("bad \xff byte")).find("\"status\":400") != std::string::npos);
}

TEST_CASE("http: one byte range at most, satisfiable, else 416", "[http]") {
  uint64_t f = 0, l = 0;
  const std::string none = "items=1-2", one = "bytes=10-19", open = "bytes=100-", suffix = "bytes=-10", many = "bytes=0-1,5-6",
                    past = "bytes=2000-", reversed = "bytes=9-3", junk = "bytes=a-b", zeroSuffix = "bytes=-0";
  CHECK(splatrel::parseByteRange(nullptr, 1000, f, l) == 200);
  CHECK(splatrel::parseByteRange(&none, 1000, f, l) == 200);
  CHECK(splatrel::parseByteRange(&one, 1000, f, l) == 206);
  CHECK((f == 10 && l == 19));
  CHECK(splatrel::parseByteRange(&open, 1000, f, l) == 206);
  CHECK((f == 100 && l == 999));
  CHECK(splatrel::parseByteRange(&suffix, 1000, f, l) == 206);
  CHECK((f == 990 && l == 999));
  for (const std::string* r : {&many, &past, &reversed, &junk, &zeroSuffix}) {
    INFO(*r);
    CHECK(splatrel::parseByteRange(r, 1000, f, l) == 416);
  }
}

TEST_CASE("http: a live server refuses multi-range, chunked, length-less and oversized requests before reading them", "[http]") {
  const auto dir = splatrel::test::freshTempDir("http_refusals");
  LiveServer s(writeTestFile(dir.string()));
  // Keep-alive: two requests on one connection.
  {
    const int fd = connectTo(s.port);
    REQUIRE(fd >= 0);
    sendAll(fd, get("/hello"));
    const std::string a = readResponse(fd, 2000);
    sendAll(fd, get("/hello"));
    const std::string b = readResponse(fd, 2000);
    ::close(fd);
    CHECK(statusOf(a) == 200);
    CHECK(a.find("hello") != std::string::npos);
    CHECK(statusOf(b) == 200);
  }
  // A single range is served from the file.
  const std::string part = roundTrip(s.port, get("/file", "Range: bytes=100-103\r\n"));
  CHECK(statusOf(part) == 206);
  CHECK(part.find("Content-Range: bytes 100-103/65536") != std::string::npos);
  REQUIRE(part.size() >= 4);
  CHECK(part.substr(part.size() - 4) == std::string{char(700 % 251), char(707 % 251), char(714 % 251), char(721 % 251)});
  CHECK(statusOf(roundTrip(s.port, get("/file"))) == 200);
  // 500 ranges: 416 at once, and twenty of them do not grow the process.
  std::string ranges = "bytes=0-65535";
  for (int k = 1; k < 500; ++k) ranges += ",0-65535";
  const long rss0 = residentKb();
  for (int k = 0; k < 20; ++k) {
    const std::string r = roundTrip(s.port, get("/file", "Range: " + ranges + "\r\n"));
    CHECK(statusOf(r) == 416);
  }
  const long grown = residentKb() - rss0;
  INFO("resident growth " << grown << " kB");
  CHECK(grown < 50 * 1024);
  // Bodies refused from the head alone: the answer comes although no body byte was sent.
  struct Early {
    std::string head;
    int status;
  };
  const std::vector<Early> early = {
      {"POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n", 411},
      {"POST /echo HTTP/1.1\r\nHost: x\r\n\r\n", 411},
      {"POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 67108864\r\n\r\n", 413},
      {"GET /hello HTTP/1.1\r\nHost: x\r\nExpect: magic\r\n\r\n", 417},
  };
  for (const auto& e : early) {
    const auto t0 = Clock::now();
    const std::string r = roundTrip(s.port, e.head, 2000);
    INFO(e.head << " -> " << r.substr(0, 120));
    CHECK(statusOf(r) == e.status);
    CHECK(msSince(t0) < 1000);
  }
  CHECK(s.bodiesSeen == 0);
  // Malformed requests are answered at once, not after a read timeout; 96 MB of headers are cut at the limit.
  auto t0 = Clock::now();
  CHECK(statusOf(roundTrip(s.port, "BROKEN\r\n\r\n")) == 400);
  CHECK(msSince(t0) < 1000);
  {
    const int fd = connectTo(s.port);
    sendAll(fd, "GET /hello HTTP/1.1\r\nHost: x\r\n");
    const std::string line = "X-Flood: " + std::string(1000, 'a') + "\r\n";
    size_t sent = 0;
    for (int k = 0; k < 100000 && sent < (96u << 20); ++k) {
      const ssize_t n = ::send(fd, line.data(), line.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n <= 0) break;
      sent += size_t(n);
    }
    const std::string r = readResponse(fd, 2000);
    ::close(fd);
    INFO("sent " << sent << " bytes of headers");
    CHECK(statusOf(r) == 431);
    CHECK(sent < (8u << 20));
  }
  CHECK(statusOf(roundTrip(s.port, get("/%ff.json"))) == 400);
  // The head ends where the parser says it does: a LF then CR LF ends the first head, so the POST after it is a
  // request of its own, not swallowed into the first.
  {
    const int fd = connectTo(s.port);
    sendAll(fd, "GET /hello HTTP/1.1\r\nHost: x\n\r\nPOST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 4\r\n\r\nabcd");
    std::string both = readResponse(fd, 2000);
    if (both.find("abcd") == std::string::npos) both += readResponse(fd, 2000);
    ::close(fd);
    INFO(both);
    CHECK(both.find("hello") != std::string::npos);
    CHECK(both.size() >= 4);
    CHECK(both.substr(both.size() - 4) == "abcd");
  }
  CHECK(statusOf(roundTrip(s.port, "\r\n" + get("/hello"))) == 200);  // an empty line before the request line
  // HEAD: the answer's head (with the length a GET would get), no body.
  const std::string headOnly = roundTrip(s.port, "HEAD /file HTTP/1.1\r\nHost: x\r\n\r\n", 1000);
  CHECK(statusOf(headOnly) == 200);
  CHECK(headOnly.find("Content-Length: 65536") != std::string::npos);
  CHECK(headOnly.size() == headOnly.find("\r\n\r\n") + 4);
  // A normal POST still works.
  const std::string ok = roundTrip(s.port, "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 4\r\n\r\nabcd");
  CHECK(statusOf(ok) == 200);
  CHECK(ok.substr(ok.size() - 4) == "abcd");
}

TEST_CASE("http: trickling and idle connections do not starve a normal client and a port in use is an error", "[http]") {
  const auto dir = splatrel::test::freshTempDir("http_starvation");
  HttpLimits limits;
  limits.maxConnections = 300;
  limits.idleMs = 60000;  // the idle connections stay until the eviction check, however slow the machine
  LiveServer s(writeTestFile(dir.string()), limits);
  // 200 idle connections and 8 that trickle a head one byte at a time.
  std::vector<int> idle;
  for (int k = 0; k < 200; ++k) idle.push_back(connectTo(s.port));
  CHECK(std::count(idle.begin(), idle.end(), -1) == 0);
  std::vector<int> trickle;
  for (int k = 0; k < 8; ++k) trickle.push_back(connectTo(s.port));
  std::atomic<bool> done{false};
  std::thread trickler([&] {
    const std::string head = get("/hello");
    for (size_t i = 0; i < head.size() && !done; ++i) {
      for (int fd : trickle) ::send(fd, &head[i], 1, MSG_NOSIGNAL);
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  double worst = 0;
  int answered = 0;
  for (int k = 0; k < 20; ++k) {
    const auto t0 = Clock::now();
    answered += statusOf(roundTrip(s.port, get("/hello"), 1500)) == 200;
    worst = std::max(worst, msSince(t0));
  }
  INFO("worst of 20 normal requests: " << worst << " ms");
  CHECK(answered == 20);
  CHECK(worst < 1000);
  // The tricklers get 408 when their head is late (3 s from its first byte), not a worker each.
  const std::string late = readResponse(trickle[0], 4000);
  CHECK(statusOf(late) == 408);
  done = true;
  trickler.join();
  // At the connection cap the longest-idle connection makes room for a new one.
  std::vector<int> more;
  for (int k = 0; k < 150; ++k) more.push_back(connectTo(s.port));
  CHECK(statusOf(roundTrip(s.port, get("/hello"))) == 200);
  CHECK(s.server->stats().evictedIdle > 0);
  CHECK(s.server->stats().peakOpen <= 300);
  for (int fd : idle) ::close(fd);
  for (int fd : trickle) ::close(fd);
  for (int fd : more) ::close(fd);
  // A second server on the port: an error naming it (no SO_REUSEPORT sharing).
  HttpServer second([](const HttpRequest&, HttpResponse&) {}, nullptr);
  try {
    second.bind("127.0.0.1", s.port);
    FAIL("a second server bound the port in use");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find("port " + std::to_string(s.port)) != std::string::npos);
    CHECK(std::string(e.what()).find("in use") != std::string::npos);
  }
}
