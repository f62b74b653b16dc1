#pragma once
// Raw HTTP/1.1 over loopback sockets for the server tests: what curl will not send (trickled heads, floods, held
// idle connections, exact bytes), and the process's resident memory.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <string>

namespace splatrel::test::rawhttp {

using Clock = std::chrono::steady_clock;

inline double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// VmRSS of /proc/PID/status (self by default), in kB.
inline long residentKb(const std::string& pid = "self") {
  std::ifstream in("/proc/" + pid + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

inline int connectTo(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(uint16_t(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

inline void sendAll(int fd, const std::string& s) {
  size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::send(fd, s.data() + off, s.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return;
    off += size_t(n);
  }
}

// Reads one response (head + Content-Length body) within timeoutMs; "" when none came.
inline std::string readResponse(int fd, int timeoutMs) {
  std::string got;
  const auto t0 = Clock::now();
  size_t want = std::string::npos;
  char buf[65536];
  while (msSince(t0) < timeoutMs) {
    if (want != std::string::npos && got.size() >= want) break;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, size_t(n));
    const size_t end = got.find("\r\n\r\n");
    if (end != std::string::npos && want == std::string::npos) {
      const size_t cl = got.find("Content-Length: ");
      want = end + 4 + (cl != std::string::npos && cl < end ? std::stoul(got.substr(cl + 16)) : 0);
    }
  }
  return got;
}

inline int statusOf(const std::string& response) { return response.size() > 12 ? std::atoi(response.c_str() + 9) : 0; }

inline std::string get(const std::string& path, const std::string& extra = "", const std::string& host = "127.0.0.1") {
  return "GET " + path + " HTTP/1.1\r\nHost: " + host + "\r\n" + extra + "\r\n";
}

// One request on a fresh connection: its response.
inline std::string roundTrip(int port, const std::string& request, int timeoutMs = 2000) {
  const int fd = connectTo(port);
  if (fd < 0) return "";
  sendAll(fd, request);
  std::string r = readResponse(fd, timeoutMs);
  ::close(fd);
  return r;
}

}  // namespace splatrel::test::rawhttp
