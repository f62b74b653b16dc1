#include "tools/http_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace splatrel {

using Clock = std::chrono::steady_clock;
using http_detail::lowerCase;
using http_detail::parseDigits;

namespace {
const char* reasonPhrase(int status) {
  switch (status) {
    case 100:
      return "Continue";
    case 200:
      return "OK";
    case 206:
      return "Partial Content";
    case 400:
      return "Bad Request";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 408:
      return "Request Timeout";
    case 409:
      return "Conflict";
    case 411:
      return "Length Required";
    case 413:
      return "Content Too Large";
    case 414:
      return "URI Too Long";
    case 415:
      return "Unsupported Media Type";
    case 416:
      return "Range Not Satisfiable";
    case 417:
      return "Expectation Failed";
    case 431:
      return "Request Header Fields Too Large";
    case 500:
      return "Internal Server Error";
    case 501:
      return "Not Implemented";
    case 503:
      return "Service Unavailable";
    case 505:
      return "HTTP Version Not Supported";
    default:
      return status < 300 ? "OK" : status < 500 ? "Client Error" : "Server Error";
  }
}
}  // namespace

// ---------------------------------------------------------------------------------------------------------------
struct HttpServer::Impl {
  enum class State { Idle, Head, Body, Busy, Writing, Lingering };
  struct Conn {
    int fd = -1;
    uint64_t id = 0;
    std::string peer;
    State state = State::Idle;
    std::string in;
    HttpRequest req;
    size_t bodyNeeded = 0;
    std::string out;
    size_t outOff = 0;
    int fileFd = -1;
    uint64_t fileOff = 0, fileEnd = 0;
    Clock::time_point deadline, lastActive, responseDeadline, responseStart;
    int served = 0;
    bool closeAfter = false;
    size_t lingered = 0;
  };
  struct Job {
    uint64_t conn;
    HttpRequest req;
  };
  struct Done {
    uint64_t conn;
    HttpResponse res;
    std::string range;
    bool hasRange = false, closeAfter = false, headOnly = false;
  };

  Handler handler;
  Guard guard;
  HttpLimits limits;
  std::vector<int> listeners;
  int wake[2] = {-1, -1};
  std::atomic<bool> stopping{false};
  std::map<uint64_t, Conn> conns;
  uint64_t nextId = 1;
  Clock::time_point acceptPausedUntil;

  std::mutex mu;  // guards jobs, done, stats
  std::condition_variable cv;
  std::deque<Job> jobs;
  std::deque<Done> done;
  bool workersStop = false;
  Stats st;

  ~Impl() {
    for (int fd : listeners) ::close(fd);
    for (auto& [id, c] : conns) closeFds(c);
    for (int fd : wake)
      if (fd >= 0) ::close(fd);
  }

  static void closeFds(Conn& c) {
    if (c.fd >= 0) ::close(c.fd);
    if (c.fileFd >= 0) ::close(c.fileFd);
    c.fd = c.fileFd = -1;
  }

  void closeConn(uint64_t id) {
    auto it = conns.find(id);
    if (it == conns.end()) return;
    closeFds(it->second);
    conns.erase(it);
  }

  void notifyLoop() {
    const char b = 1;
    [[maybe_unused]] ssize_t n = ::write(wake[1], &b, 1);
  }

  void workerLoop() {
    for (;;) {
      Job job;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return workersStop || !jobs.empty(); });
        if (workersStop) return;
        job = std::move(jobs.front());
        jobs.pop_front();
      }
      Done d;
      d.conn = job.conn;
      try {
        handler(job.req, d.res);
      } catch (const std::exception& e) {
        d.res = HttpResponse{};
        d.res.status = 500;
        d.res.contentType = "application/json";
        d.res.body = httpErrorJson(500, e.what());
      }
      if (const std::string* r = job.req.header("range")) d.range = *r, d.hasRange = true;
      const std::string* connection = job.req.header("connection");
      const std::string cl = connection ? lowerCase(*connection) : "";
      d.headOnly = job.req.method == "HEAD";
      d.closeAfter = cl.find("close") != std::string::npos || (job.req.versionMinor == 0 && cl.find("keep-alive") == std::string::npos);
      {
        std::lock_guard<std::mutex> lock(mu);
        done.push_back(std::move(d));
      }
      notifyLoop();
    }
  }

  // Queues a response on the connection and switches it to writing.
  void respond(Conn& c, HttpResponse& res, const std::string* range, bool closeAfter, bool headOnly = false) {
    uint64_t size = res.body.size(), first = 0, last = size ? size - 1 : 0;
    int status = res.status;
    bool file = res.fileFd >= 0;
    if (file) {
      struct stat sb {};
      if (::fstat(res.fileFd, &sb) != 0) {
        status = 500, file = false, res.contentType = "application/json", res.body = httpErrorJson(500, "cannot read the file");
        size = res.body.size(), last = size - 1;
      } else {
        size = uint64_t(sb.st_size), last = size ? size - 1 : 0;
      }
    }
    if (file && status == 200) {
      const int rs = parseByteRange(range, size, first, last);
      if (rs == 416) {
        status = 416, file = false, res.contentType = "application/json";
        res.body = httpErrorJson(416, "one satisfiable byte range at most (bytes=A-B, A-, -N)");
        res.headers.emplace_back("Content-Range", "bytes */" + std::to_string(size));
      } else if (rs == 206) {
        status = 206;
        res.headers.emplace_back("Content-Range",
                                 "bytes " + std::to_string(first) + "-" + std::to_string(last) + "/" + std::to_string(size));
      }
    }
    const uint64_t length = file ? (size ? last - first + 1 : 0) : res.body.size();
    c.served++;
    c.closeAfter = closeAfter || c.served >= limits.maxRequestsPerConnection || stopping;
    std::string head = "HTTP/1.1 " + std::to_string(status) + " " + reasonPhrase(status) + "\r\n";
    if (!res.contentType.empty()) head += "Content-Type: " + res.contentType + "\r\n";
    head += "Content-Length: " + std::to_string(length) + "\r\n";
    if (file) head += "Accept-Ranges: bytes\r\n";
    for (const auto& [k, v] : res.headers) head += k + ": " + v + "\r\n";
    head += c.closeAfter ? "Connection: close\r\n\r\n" : "Connection: keep-alive\r\n\r\n";
    c.out = std::move(head);
    if (!file && !headOnly) c.out += res.body;
    c.outOff = 0;
    if (c.fileFd >= 0) ::close(c.fileFd);
    c.fileFd = -1;
    if (file && length > 0 && !headOnly) {
      c.fileFd = res.fileFd, res.fileFd = -1;
      c.fileOff = first, c.fileEnd = last + 1;
    }
    c.state = State::Writing;
    c.responseStart = Clock::now();
    c.responseDeadline = c.responseStart + std::chrono::milliseconds(limits.responseMs);
    c.deadline = std::min(c.responseDeadline, c.responseStart + std::chrono::milliseconds(limits.writeStallMs));
  }

  size_t queuedBytes() const {
    size_t n = 0;
    for (const auto& [id, c] : conns) n += c.out.size() - c.outOff;
    return n;
  }

  void respondError(Conn& c, int status, const std::string& message) {
    HttpResponse res;
    res.status = status;
    res.contentType = "application/json";
    res.body = httpErrorJson(status, message);
    res.headers.emplace_back("Cache-Control", "no-store");
    respond(c, res, nullptr, true);
    std::lock_guard<std::mutex> lock(mu);
    st.refusedEarly++;
  }

  // Parses what has arrived; moves the connection to Busy (dispatched), Writing (refused) or leaves it waiting.
  void process(Conn& c) {
    const auto now = Clock::now();
    if (c.state == State::Idle && !c.in.empty()) {
      c.state = State::Head;
      c.deadline = now + std::chrono::milliseconds(limits.headMs);
    }
    if (c.state == State::Head) {
      // Empty lines before a request line are ignored (RFC 9112 2.2).
      size_t lead = 0;
      while (lead < c.in.size() && (c.in[lead] == '\n' || (c.in[lead] == '\r' && lead + 1 < c.in.size() && c.in[lead + 1] == '\n')))
        lead += c.in[lead] == '\r' ? 2 : 1;
      if (lead) c.in.erase(0, lead);
      if (c.in.empty()) return;
      // The head ends at the first empty line, by the parser's own rule: LF, or CR LF, after a line's LF.
      size_t end = std::string::npos, endLen = 0;
      for (size_t i = c.in.find('\n'); i != std::string::npos; i = c.in.find('\n', i + 1)) {
        if (i + 1 < c.in.size() && c.in[i + 1] == '\n') {
          end = i, endLen = 2;
          break;
        }
        if (i + 2 < c.in.size() && c.in[i + 1] == '\r' && c.in[i + 2] == '\n') {
          end = i, endLen = 3;
          break;
        }
      }
      if (end == std::string::npos) {
        if (c.in.size() > limits.maxHeadBytes)
          respondError(c, 431, "the request head is larger than " + std::to_string(limits.maxHeadBytes) + " bytes");
        return;
      }
      std::string error;
      c.req = HttpRequest{};
      c.req.peer = c.peer;
      const int bad = parseRequestHead(std::string_view(c.in).substr(0, end + endLen), limits, c.req, error);
      if (bad) return respondError(c, bad, error);
      c.in.erase(0, end + endLen);
      HttpResponse early;
      if (const std::string* r = c.req.header("range"); r && r->find(',') != std::string::npos) {
        early.status = 416, early.contentType = "application/json";
        early.body = httpErrorJson(416, "one byte range at most");
        respond(c, early, nullptr, true);
        std::lock_guard<std::mutex> lock(mu);
        st.refusedEarly++;
        return;
      }
      if (guard && guard(c.req, early)) {
        respond(c, early, nullptr, true);
        std::lock_guard<std::mutex> lock(mu);
        st.refusedEarly++;
        return;
      }
      if (c.req.header("transfer-encoding"))
        return respondError(c, 411, "Transfer-Encoding is not accepted: send the body with a Content-Length");
      const std::string* length = c.req.header("content-length");
      const bool wantsBody = c.req.method == "POST" || c.req.method == "PUT" || c.req.method == "PATCH";
      if (!length && wantsBody) return respondError(c, 411, "a " + c.req.method + " needs a Content-Length");
      const long long n = length ? parseDigits(*length) : 0;
      if (n > (long long)limits.maxBodyBytes)
        return respondError(
            c, 413, "the request body is too large (" + std::to_string(n) + " bytes; at most " + std::to_string(limits.maxBodyBytes) + ")");
      c.bodyNeeded = size_t(n);
      if (const std::string* e = c.req.header("expect")) {
        if (lowerCase(*e) != "100-continue") return respondError(c, 417, "unsupported Expect header (only 100-continue)");
        if (n > 0 && c.in.empty()) {
          static const char cont[] = "HTTP/1.1 100 Continue\r\n\r\n";
          [[maybe_unused]] ssize_t w = ::send(c.fd, cont, sizeof cont - 1, MSG_NOSIGNAL);
        }
      }
      c.state = State::Body;
      c.deadline = now + std::chrono::milliseconds(limits.bodyMs);
    }
    if (c.state == State::Body) {
      if (c.in.size() < c.bodyNeeded) return;
      if (c.in.size() == c.bodyNeeded) {
        c.req.body = std::move(c.in);
        c.in = std::string();
      } else {
        c.req.body.assign(c.in, 0, c.bodyNeeded);
        c.in.erase(0, c.bodyNeeded);
        c.in.shrink_to_fit();
      }
      c.state = State::Busy;
      {
        std::lock_guard<std::mutex> lock(mu);
        jobs.push_back(Job{c.id, std::move(c.req)});
        st.requests++;
      }
      cv.notify_one();
    }
  }

  // Returns false when the connection is finished (to close).
  bool onReadable(Conn& c) {
    char buf[16384];
    for (;;) {
      const ssize_t n = ::recv(c.fd, buf, sizeof buf, 0);
      if (n == 0) return false;
      if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
      c.lastActive = Clock::now();
      if (c.state == State::Lingering) {
        c.lingered += size_t(n);
        if (c.lingered > (1u << 20)) return false;
        continue;
      }
      c.in.append(buf, size_t(n));
      process(c);
      if (c.state != State::Idle && c.state != State::Head && c.state != State::Body) return true;
      if (c.in.size() > limits.maxHeadBytes + limits.maxBodyBytes + sizeof buf) return false;
    }
  }

  bool onWritable(Conn& c) {
    for (;;) {
      if (c.outOff == c.out.size()) {
        if (c.fileFd >= 0 && c.fileOff < c.fileEnd) {
          c.out.resize(size_t(std::min<uint64_t>(65536, c.fileEnd - c.fileOff)));
          const ssize_t r = ::pread(c.fileFd, c.out.data(), c.out.size(), off_t(c.fileOff));
          if (r <= 0) return false;  // the file shrank under us: the length already sent cannot be met
          c.out.resize(size_t(r));
          c.outOff = 0;
          c.fileOff += uint64_t(r);
        } else {
          if (c.fileFd >= 0) ::close(c.fileFd);
          c.fileFd = -1;
          c.out.clear(), c.out.shrink_to_fit();
          c.outOff = 0;
          if (c.closeAfter) {
            // Lingering close: what the client still sends is read and dropped for a moment, so the kernel does
            // not answer it with a reset that would discard the response before the client reads it.
            ::shutdown(c.fd, SHUT_WR);
            c.state = State::Lingering;
            c.deadline = Clock::now() + std::chrono::milliseconds(1000);
            return true;
          }
          c.state = State::Idle;
          c.lastActive = Clock::now();
          c.deadline = c.lastActive + std::chrono::milliseconds(limits.idleMs);
          c.in.shrink_to_fit();
          process(c);  // a pipelined request already read
          return true;
        }
      }
      const ssize_t n = ::send(c.fd, c.out.data() + c.outOff, c.out.size() - c.outOff, MSG_NOSIGNAL);
      if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
      c.outOff += size_t(n);
      c.deadline = std::min(c.responseDeadline, Clock::now() + std::chrono::milliseconds(limits.writeStallMs));
    }
  }

  void acceptAll(int lfd) {
    for (;;) {
      sockaddr_storage sa{};
      socklen_t len = sizeof sa;
      const int fd = ::accept4(lfd, reinterpret_cast<sockaddr*>(&sa), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (fd < 0) {
        // Out of descriptors: the listener stays readable, so it is left out of poll for a moment (no spinning).
        if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM)
          acceptPausedUntil = Clock::now() + std::chrono::milliseconds(100);
        return;
      }
      if (int(conns.size()) >= limits.maxConnections) {
        // The longest-idle connection makes room, else the one writing its answer the longest; with neither
        // (all parsing or busy), the new one is closed.
        uint64_t victim = 0;
        Clock::time_point oldest = Clock::time_point::max();
        for (const auto& [id, c] : conns)
          if (c.state == State::Idle && c.lastActive < oldest) oldest = c.lastActive, victim = id;
        for (const auto& [id, c] : conns)
          if (!victim && c.state == State::Writing && c.responseStart < oldest) oldest = c.responseStart, victim = id;
        if (!victim) {
          ::close(fd);
          continue;
        }
        closeConn(victim);
        std::lock_guard<std::mutex> lock(mu);
        st.evictedIdle++;
      }
      char host[INET6_ADDRSTRLEN] = "?";
      if (sa.ss_family == AF_INET) ::inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(&sa)->sin_addr, host, sizeof host);
      else if (sa.ss_family == AF_INET6) ::inet_ntop(AF_INET6, &reinterpret_cast<sockaddr_in6*>(&sa)->sin6_addr, host, sizeof host);
      Conn c;
      c.fd = fd;
      c.id = nextId++;
      c.peer = host;
      c.lastActive = Clock::now();
      c.deadline = c.lastActive + std::chrono::milliseconds(limits.idleMs);
      conns.emplace(c.id, std::move(c));
      std::lock_guard<std::mutex> lock(mu);
      st.accepted++;
      st.open = int(conns.size());
      st.peakOpen = std::max(st.peakOpen, st.open);
    }
  }

  void run() {
    std::vector<std::thread> workers;
    for (int k = 0; k < std::max(1, limits.workers); ++k) workers.emplace_back([this] { workerLoop(); });
    std::vector<pollfd> pfds;
    std::vector<uint64_t> ids;
    while (!stopping) {
      pfds.clear(), ids.clear();
      pfds.push_back({wake[0], POLLIN, 0});
      const bool acceptPaused = Clock::now() < acceptPausedUntil;
      for (int fd : listeners) pfds.push_back({fd, short(acceptPaused ? 0 : POLLIN), 0});
      const size_t first = pfds.size();
      auto now = Clock::now();
      int timeoutMs = acceptPaused ? 100 : 1000;
      for (auto& [id, c] : conns) {
        short ev = 0;
        if (c.state == State::Idle || c.state == State::Head || c.state == State::Body || c.state == State::Lingering) ev = POLLIN;
        if (c.state == State::Writing) ev = POLLOUT;
        if (c.state != State::Busy) {
          const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(c.deadline - now).count();
          timeoutMs = int(std::clamp<long long>(left + 1, 0, timeoutMs));
        }
        pfds.push_back({c.fd, ev, 0});
        ids.push_back(id);
      }
      const int r = ::poll(pfds.data(), nfds_t(pfds.size()), timeoutMs);
      if (r < 0 && errno != EINTR) break;
      if (pfds[0].revents & POLLIN) {
        char buf[256];
        while (::read(wake[0], buf, sizeof buf) > 0) {}
      }
      if (stopping) break;
      // Finished responses.
      std::deque<Done> finished;
      {
        std::lock_guard<std::mutex> lock(mu);
        finished.swap(done);
      }
      for (auto& d : finished) {
        auto it = conns.find(d.conn);
        if (it == conns.end()) continue;
        if (d.res.fileFd < 0 && d.res.body.size() > 0 && queuedBytes() + d.res.body.size() > limits.maxQueuedBytes) {
          d.res = HttpResponse{};
          d.res.status = 503, d.res.contentType = "application/json";
          d.res.body = httpErrorJson(503, "too many answers waiting for slow readers; try again");
          d.closeAfter = true;
        }
        respond(it->second, d.res, d.hasRange ? &d.range : nullptr, d.closeAfter, d.headOnly);
        if (!onWritable(it->second)) closeConn(d.conn);
      }
      for (size_t k = 1; k < first; ++k)
        if (pfds[k].revents & POLLIN) acceptAll(pfds[k].fd);
      for (size_t k = first; k < pfds.size(); ++k) {
        auto it = conns.find(ids[k - first]);
        if (it == conns.end() || !pfds[k].revents) continue;
        Conn& c = it->second;
        bool keep = true;
        if (pfds[k].revents & (POLLERR | POLLNVAL)) keep = false;
        else if ((pfds[k].revents & (POLLIN | POLLHUP)) && c.state != State::Writing && c.state != State::Busy) keep = onReadable(c);
        else if (pfds[k].revents & POLLOUT) keep = onWritable(c);
        if (keep && c.state == State::Writing && c.outOff == 0 && !c.out.empty()) keep = onWritable(c);  // a refusal queued just now
        if (!keep) closeConn(it->first);
      }
      // Deadlines.
      now = Clock::now();
      std::vector<uint64_t> expired;
      for (auto& [id, c] : conns)
        if (c.state != State::Busy && now >= c.deadline) expired.push_back(id);
      for (uint64_t id : expired) {
        Conn& c = conns[id];
        if (c.state == State::Head || c.state == State::Body) {
          {
            std::lock_guard<std::mutex> lock(mu);
            st.timedOut++;
          }
          respondError(c, 408,
                       c.state == State::Head ? "the request head did not arrive in time" : "the request body did not arrive in time");
          if (onWritable(c) && c.state == State::Writing) continue;
          if (c.state == State::Lingering) continue;
        }
        closeConn(id);
      }
      std::lock_guard<std::mutex> lock(mu);
      st.open = int(conns.size());
    }
    {
      std::lock_guard<std::mutex> lock(mu);
      workersStop = true;
    }
    cv.notify_all();
    for (auto& w : workers) w.join();
    for (auto& [id, c] : conns) closeFds(c);
    conns.clear();
  }
};

HttpServer::HttpServer(Handler handler, Guard guard, HttpLimits limits) : impl_(std::make_unique<Impl>()) {
  impl_->handler = std::move(handler);
  impl_->guard = std::move(guard);
  impl_->limits = limits;
  // Every connection may hold a socket and a file: the soft descriptor limit up to the hard one.
  rlimit rl{};
  if (::getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur < rl.rlim_max) {
    rl.rlim_cur = rl.rlim_max;
    ::setrlimit(RLIMIT_NOFILE, &rl);
  }
  if (::pipe2(impl_->wake, O_NONBLOCK | O_CLOEXEC) != 0)
    throw std::runtime_error(std::string("cannot create a pipe: ") + std::strerror(errno));
}

HttpServer::~HttpServer() = default;

int HttpServer::bind(const std::string& host, int port) {
  // Port 0 on a name with two address families: the second may find the first one's port taken; try again.
  for (int attempt = 0;; ++attempt) {
    try {
      return bindOnce(host, port);
    } catch (const std::runtime_error&) {
      for (int fd : impl_->listeners) ::close(fd);
      impl_->listeners.clear();
      if (port != 0 || attempt == 4) throw;
    }
  }
}

int HttpServer::bindOnce(const std::string& host, int port) {
  if (port < 0 || port > 65535) throw std::runtime_error("port " + std::to_string(port) + " is not in 0..65535");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* res = nullptr;
  const std::string h = host.size() > 2 && host.front() == '[' && host.back() == ']' ? host.substr(1, host.size() - 2) : host;
  if (const int e = ::getaddrinfo(h.c_str(), std::to_string(port).c_str(), &hints, &res); e != 0)
    throw std::runtime_error("cannot resolve --host " + host + ": " + gai_strerror(e));
  int bound = port;
  std::string firstError;
  for (addrinfo* ai = res; ai; ai = ai->ai_next) {
    const int fd = ::socket(ai->ai_family, ai->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, ai->ai_protocol);
    if (fd < 0) continue;
    int one = 1;
    // SO_REUSEADDR (a restart binds while old connections linger in TIME_WAIT), never SO_REUSEPORT: a second
    // server on the port must fail, not share its requests.
    ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (ai->ai_family == AF_INET6) ::setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &one, sizeof one);
    if (bound != port) {  // port 0: the other addresses of the name on the port the first one got
      if (ai->ai_family == AF_INET) reinterpret_cast<sockaddr_in*>(ai->ai_addr)->sin_port = htons(uint16_t(bound));
      if (ai->ai_family == AF_INET6) reinterpret_cast<sockaddr_in6*>(ai->ai_addr)->sin6_port = htons(uint16_t(bound));
    }
    if (::bind(fd, ai->ai_addr, ai->ai_addrlen) != 0 || ::listen(fd, SOMAXCONN) != 0) {
      const int e = errno;
      ::close(fd);
      if (e == EADDRINUSE) {
        ::freeaddrinfo(res);
        throw std::runtime_error("port " + std::to_string(bound) + " on " + host +
                                 " is in use (another splatrel serve?); --port 0 picks a free one");
      }
      if (firstError.empty()) firstError = std::strerror(e);
      continue;
    }
    if (bound == 0) {
      sockaddr_storage sa{};
      socklen_t len = sizeof sa;
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len);
      bound =
          ntohs(sa.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&sa)->sin6_port : reinterpret_cast<sockaddr_in*>(&sa)->sin_port);
    }
    impl_->listeners.push_back(fd);
  }
  ::freeaddrinfo(res);
  if (impl_->listeners.empty())
    throw std::runtime_error("cannot listen on " + host + ":" + std::to_string(port) + (firstError.empty() ? "" : ": " + firstError));
  return bound;
}

void HttpServer::run() { impl_->run(); }

void HttpServer::stop() {
  impl_->stopping = true;
  impl_->notifyLoop();
}

HttpServer::Stats HttpServer::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->st;
}

}  // namespace splatrel
