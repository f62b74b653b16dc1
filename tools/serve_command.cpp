// splatrel serve RUN: the browser viewer. A local HTTP server of our own (tools/http_server.h: deadlines and size
// bounds on every request, one poll loop for the connections) with the page compiled into the binary (tools/viewer/)
// and a small JSON API over ViewerSession. The threat model and the limits: docs/viewer.md.
#include "tools/serve_command.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <set>

#include "tools/cli_args.h"
#include "tools/embedded_files.h"
#include "tools/graph_commands.h"
#include "tools/http_server.h"
#include "tools/viewer_session.h"

namespace splatrel {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
HttpServer* g_server = nullptr;
void stopServer(int) {
  if (g_server) g_server->stop();
}

const char* mimeOf(const std::string& name) {
  const std::string ext = fs::path(name).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".jpg" || ext == ".jpeg") return "image/jpeg";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".ply") return "application/octet-stream";
  return nullptr;  // not served
}

const char* mimeOrBinary(const std::string& name) {
  const char* m = mimeOf(name);
  return m ? m : "application/octet-stream";
}

void sendJson(HttpResponse& res, int status, const json& j) {
  res.status = status;
  res.contentType = "application/json";
  res.body = j.dump(-1, ' ', false, json::error_handler_t::replace);
}

void sendError(HttpResponse& res, int status, const std::string& message) {
  res.status = status;
  res.contentType = "application/json";
  res.body = httpErrorJson(status, message);
}

// The request body as a JSON object (400 otherwise).
json bodyJson(const HttpRequest& req) {
  json j = json::parse(req.body, nullptr, false);
  if (j.is_discarded()) throw BadRequest(400, "the request body is not JSON");
  if (!j.is_object()) throw BadRequest(400, "the request body must be a JSON object");
  return j;
}

// A file of the run folder, opened once and checked on the open descriptor: a relative path without "." or "..",
// each folder opened beneath the last with O_NOFOLLOW (a symlink anywhere on the way is refused, so a swap between
// a check and the open cannot lead outside), a regular file with one link and a known extension.
int openRunFile(int runFd, const std::string& rel) {
  if (rel.empty() || rel.size() > 512 || rel[0] == '/' || rel.find('\\') != std::string::npos)
    throw BadRequest(400, "a run file is a relative path inside the run folder");
  std::vector<std::string> parts;
  for (size_t a = 0; a <= rel.size();) {
    const size_t b = std::min(rel.find('/', a), rel.size());
    const std::string part = rel.substr(a, b - a);
    if (part == "..") throw BadRequest(400, "a run file path must not contain '..'");
    if (part.empty() || part == ".") throw BadRequest(400, "a run file path has an empty or '.' part");
    parts.push_back(part);
    a = b + 1;
  }
  if (!mimeOf(parts.back())) throw BadRequest(404, "no such file in the run: " + rel);
  int dir = runFd;
  auto closeDir = [&] {
    if (dir != runFd) ::close(dir);
  };
  for (size_t k = 0; k + 1 < parts.size(); ++k) {
    const int next = ::openat(dir, parts[k].c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    closeDir();
    if (next < 0 && (errno == EMFILE || errno == ENFILE)) throw BadRequest(503, "the server has no file descriptor left; try again");
    if (next < 0) throw BadRequest(404, "no such file in the run: " + rel + " (symlinks are not followed)");
    dir = next;
  }
  const int fd = ::openat(dir, parts.back().c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
  closeDir();
  if (fd < 0 && (errno == EMFILE || errno == ENFILE)) throw BadRequest(503, "the server has no file descriptor left; try again");
  if (fd < 0) throw BadRequest(404, "no such file in the run: " + rel + (errno == ELOOP ? " (symlinks are not followed)" : ""));
  struct stat sb {};
  if (::fstat(fd, &sb) != 0 || !S_ISREG(sb.st_mode) || sb.st_nlink != 1) {
    ::close(fd);
    throw BadRequest(404, "no such file in the run: " + rel + " (only regular files with one link are served)");
  }
  return fd;
}

bool isLoopback(const std::string& host) { return host == "127.0.0.1" || host == "localhost" || host == "::1" || host == "[::1]"; }
bool isWildcard(const std::string& host) { return host == "0.0.0.0" || host == "::" || host == "[::]"; }

using http_detail::lowerCase;

bool isIpLiteral(const std::string& name) {
  if (name.size() > 2 && name.front() == '[' && name.back() == ']') return true;
  return !name.empty() && name.find_first_not_of("0123456789.") == std::string::npos;
}

// The DNS-rebinding and cross-site guard, before any body is read (docs/viewer.md): the Host must name this
// server (loopback names, or what --host gave, with the bound port); an Origin must be the page's own; JSON routes
// take only application/json (a cross-site text/plain POST needs no preflight).
struct RequestGuard {
  std::string host;
  int port = 0;
  bool operator()(const HttpRequest& req, HttpResponse& res) const {
    const std::string* hostHeader = req.header("host");
    const std::string hv = hostHeader ? lowerCase(*hostHeader) : "";
    std::string name = hv, portPart;
    if (!hv.empty() && hv[0] == '[') {
      const size_t close = hv.find(']');
      name = close == std::string::npos ? hv : hv.substr(0, close + 1);
      portPart = close != std::string::npos && close + 1 < hv.size() && hv[close + 1] == ':' ? hv.substr(close + 2) : "";
    } else if (const size_t colon = hv.rfind(':'); colon != std::string::npos) {
      name = hv.substr(0, colon), portPart = hv.substr(colon + 1);
    }
    const bool portOk = portPart.empty() ? port == 80 : portPart == std::to_string(port);
    const bool nameOk =
        isLoopback(name) || name == lowerCase(host) || name == "[" + lowerCase(host) + "]" || (isWildcard(host) && isIpLiteral(name));
    if (!hostHeader || !portOk || !nameOk) {
      sendError(res, 403,
                "Host '" + (hostHeader ? *hostHeader : std::string()) +
                    "' is not this server (the viewer answers only its own address: DNS rebinding guard)");
      return true;
    }
    if (const std::string* origin = req.header("origin"); origin && lowerCase(*origin) != "http://" + hv) {
      sendError(res, 403, "cross-origin request from '" + *origin + "' refused");
      return true;
    }
    if (const std::string* site = req.header("sec-fetch-site"); site && *site == "cross-site") {
      sendError(res, 403, "cross-site request refused");
      return true;
    }
    if (req.method == "POST") {
      const std::string* type = req.header("content-type");
      std::string media = type ? lowerCase(type->substr(0, type->find(';'))) : "";
      while (!media.empty() && media.back() == ' ') media.pop_back();
      if (media != "application/json") {
        sendError(res, 415, "the body must be sent as Content-Type: application/json");
        return true;
      }
    }
    return false;
  }
};

using Route = std::function<void(const HttpRequest&, HttpResponse&)>;

// Maps the session's refusals to their status and anything else to 500, always as JSON.
void dispatch(const std::map<std::pair<std::string, std::string>, Route>& routes, const Route& runFiles, const HttpRequest& req,
              HttpResponse& res) {
  res.headers = {{"Cache-Control", "no-store"},
                 {"X-Content-Type-Options", "nosniff"},
                 {"Cross-Origin-Resource-Policy", "same-origin"},
                 {"X-Frame-Options", "DENY"}};
  try {
    // HEAD is answered as GET is, without the body (the transport leaves it out).
    const std::string method = req.method == "HEAD" ? "GET" : req.method;
    if (auto it = routes.find({method, req.path}); it != routes.end()) it->second(req, res);
    else if (method == "GET" && req.path.rfind("/run/", 0) == 0) runFiles(req, res);
    else throw BadRequest(404, "no such route (docs/viewer.md lists the API)");
  } catch (const BadRequest& e) {
    sendError(res, e.status, e.what());
  } catch (const json::exception& e) {
    sendError(res, 400, std::string("bad JSON field: ") + e.what());
  } catch (const std::exception& e) {
    sendError(res, 500, e.what());
  }
}

struct ServeOptions {
  GraphCommandOptions graph;
  int port = 8080;
  std::string host = "127.0.0.1";
};

const options::Table<ServeOptions>& serveCommandTable() {
  using S = ServeOptions;
  static const options::Table<S> table = options::concat(
      {options::number("--port", "port", &S::port, 0, 65535, "P", "the port (0: any free port, printed)"),
       options::choice("--host", "host", &S::host, {},
                       "the address to bind: loopback unless told otherwise (anyone who reaches another can use the viewer)")},
      options::lift(graphOptionTable(), &S::graph));
  return table;
}
}  // namespace

cli::CommandFlags serveCommandFlags() { return cli::commandFlags(serveCommandTable()); }

int cmdServe(int argc, char** argv) {
  ServeOptions o;
  cli::Args a = cli::parseCommandLine(argc, argv, serveCommandTable(), o);
  if (a.positional().size() != 1) throw cli::UsageError("serve takes one RUN");
  const std::string run = a.positional()[0];
  const int port = o.port;
  const std::string host = o.host;
  // The port first: a port in use is reported before the run loads.
  std::unique_ptr<ViewerSession> sessionPtr;
  std::map<std::pair<std::string, std::string>, Route> routes;
  Route runFiles;
  RequestGuard guard{host, port};
  HttpServer svr([&](const HttpRequest& req, HttpResponse& res) { dispatch(routes, runFiles, req, res); },
                 [&](const HttpRequest& req, HttpResponse& res) { return guard(req, res); });
  const int bound = svr.bind(host, port);
  guard.port = bound;  // --port 0: the port chosen
  std::printf("loading %s ...\n", run.c_str());
  std::fflush(stdout);
  sessionPtr = std::make_unique<ViewerSession>(o.graph, run);
  ViewerSession& session = *sessionPtr;
  const int runFd = ::open(run.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (runFd < 0) throw std::runtime_error("cannot open the run folder " + run + ": " + std::strerror(errno));

  // The page.
  for (const auto& f : embeddedViewerFiles()) {
    const EmbeddedFile* file = &f;
    routes[{"GET", f.name == "index.html" ? "/" : "/" + f.name}] = [file](const HttpRequest&, HttpResponse& res) {
      res.contentType = mimeOrBinary(file->name);
      res.body.assign(file->data, file->size);
    };
  }
  // The API.
  routes[{"GET", "/api/info"}] = [&](const HttpRequest&, HttpResponse& res) { sendJson(res, 200, session.info()); };
  routes[{"POST", "/api/render"}] = [&](const HttpRequest& req, HttpResponse& res) {
    const json r = bodyJson(req);
    const bool png = r.contains("format") && r["format"] == "png";
    EncodedImage img = session.render(session.requestCamera(r), !png);
    res.contentType = img.mime;
    res.body = std::move(img.bytes);
  };
  routes[{"POST", "/api/query"}] = [&](const HttpRequest& req, HttpResponse& res) {
    const json r = bodyJson(req);
    sendJson(res, 200, session.query(session.requestCamera(r), r));
  };
  routes[{"GET", "/api/graph"}] = [&](const HttpRequest&, HttpResponse& res) { sendJson(res, 200, session.graph()); };
  routes[{"POST", "/api/highlight"}] = [&](const HttpRequest& req, HttpResponse& res) {
    const json r = bodyJson(req);
    const long instance = requestInteger(r, "instance", 0, 1L << 30);
    sendJson(res, 200, session.highlight(session.requestCamera(r), int(instance), r.value("format", "") == "jpeg"));
  };
  routes[{"POST", "/api/segment"}] = [&](const HttpRequest& req, HttpResponse& res) {
    const json r = bodyJson(req);
    if (!r.contains("text") || !r["text"].is_string() || r["text"].get<std::string>().find_first_not_of(" \t") == std::string::npos)
      throw BadRequest(400, "'text' must be a query like \"the cup standing on the table\"");
    if (r["text"].get<std::string>().size() > 200) throw BadRequest(400, "'text' is longer than 200 characters");
    sendJson(res, 200, session.segment(session.requestCamera(r), r["text"].get<std::string>(), r.value("format", "") == "jpeg"));
  };
  routes[{"POST", "/api/anchor"}] = [&](const HttpRequest& req, HttpResponse& res) { sendJson(res, 200, session.anchor(bodyJson(req))); };
  // Files of the run folder (renders, graph pictures, the report): only inside it, never active content of the
  // viewer's origin (a sandboxing policy: a run's HTML or SVG cannot script the API).
  runFiles = [&](const HttpRequest& req, HttpResponse& res) {
    const std::string rel = req.path.substr(5);
    res.fileFd = openRunFile(runFd, rel);
    res.contentType = mimeOf(rel);
    res.headers.emplace_back("Content-Security-Policy", "sandbox; default-src 'none'; img-src data:; style-src 'unsafe-inline'");
  };

  if (!isLoopback(host))
    std::fprintf(stderr, "warning: --host %s: the viewer answers anyone who can reach this address (no authentication)\n", host.c_str());
  g_server = &svr;
  std::signal(SIGINT, stopServer);
  std::signal(SIGTERM, stopServer);
  std::printf("serving %s at http://%s:%d/ (Ctrl-C stops)\n", run.c_str(),
              host.find(':') != std::string::npos ? ("[" + host + "]").c_str() : host.c_str(), bound);
  std::fflush(stdout);
  svr.run();
  g_server = nullptr;
  ::close(runFd);
  return 0;
}

}  // namespace splatrel
