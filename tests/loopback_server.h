#pragma once
// A minimal HTTP/1.1 server on 127.0.0.1 for tests of the HTTP clients: one thread, one request per
// connection, a handler that maps (path, body) to (status, body), and a log of what it was asked.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace splatrel::test {

class LoopbackServer {
 public:
  struct Request {
    std::string path, body, headers;
  };
  using Handler = std::function<std::pair<int, std::string>(const Request&)>;

  explicit LoopbackServer(Handler h) : handler_(std::move(h)) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    int one = 1;
    ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;  // any free port
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    ::listen(fd_, 16);
    thread_ = std::thread([this] { serve(); });
  }
  ~LoopbackServer() {
    stop_ = true;
    ::shutdown(fd_, SHUT_RDWR);
    ::close(fd_);
    thread_.join();
  }
  std::string url(const std::string& path) const { return "http://127.0.0.1:" + std::to_string(port_) + path; }
  std::vector<Request> requests() {
    std::lock_guard<std::mutex> l(m_);
    return log_;
  }

 private:
  void serve() {
    while (!stop_) {
      int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) break;
      std::string data;
      char buf[65536];
      size_t headerEnd = std::string::npos, need = 0;
      while (true) {
        ssize_t n = ::recv(c, buf, sizeof buf, 0);
        if (n <= 0) break;
        data.append(buf, size_t(n));
        if (headerEnd == std::string::npos && (headerEnd = data.find("\r\n\r\n")) != std::string::npos) {
          std::string h = data.substr(0, headerEnd);
          for (auto& ch : h) ch = char(std::tolower(static_cast<unsigned char>(ch)));
          size_t cl = h.find("content-length:");
          need = cl == std::string::npos ? 0 : std::stoul(h.substr(cl + 15));
        }
        if (headerEnd != std::string::npos && data.size() >= headerEnd + 4 + need) break;
      }
      Request r;
      if (headerEnd != std::string::npos) {
        r.headers = data.substr(0, headerEnd);
        size_t sp = r.headers.find(' '), sp2 = r.headers.find(' ', sp + 1);
        r.path = r.headers.substr(sp + 1, sp2 - sp - 1);
        r.body = data.substr(headerEnd + 4);
      }
      {
        std::lock_guard<std::mutex> l(m_);
        log_.push_back(r);
      }
      auto [status, body] = handler_(r);
      std::string resp = "HTTP/1.1 " + std::to_string(status) +
                         " X\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
                         "\r\nConnection: close\r\n\r\n" + body;
      size_t off = 0;
      while (off < resp.size()) {
        ssize_t n = ::send(c, resp.data() + off, resp.size() - off, MSG_NOSIGNAL);
        if (n <= 0) break;
        off += size_t(n);
      }
      ::close(c);
    }
  }
  Handler handler_;
  int fd_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex m_;
  std::vector<Request> log_;
};

}  // namespace splatrel::test
