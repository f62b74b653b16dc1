// `splatrel serve` as its users meet it: the JSON API with curl-like requests, 200 concurrent hostile requests, and
// the page in Debian's headless Chromium (tests/browser/viewer_test.mjs, puppeteer-core) clicking an object and
// asking a relation, its screenshot scored against the dataset's instance map.
#include <catch2/catch.hpp>

#include <curl/curl.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "engine/io/image_io.h"
#include "tests/raw_http.h"
#include "tests/temp_dir.h"
#include "tools/relevancy_pictures.h"

extern char** environ;

namespace fs = std::filesystem;
using nlohmann::json;
using splatrel::Image;
using splatrel::loadImage;
using splatrel::loadPng16;

namespace {
int runQuiet(const std::string& args) {
  const std::string cmd = std::string(SPLATREL_BINARY) + " " + args + " > /dev/null 2>&1";
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// A fitted run with a field: the default scene at a small size.
fs::path fittedRun(const fs::path& dir, int views, int size, int steps) {
  const fs::path data = dir / "data", run = dir / "run";
  const std::string sz = std::to_string(size) + "x" + std::to_string(size);
  REQUIRE(runQuiet("scene " + std::string(SPLATREL_SOURCE_DIR) + "/assets/scenes/living_room.gltf -o " + data.string() + " --views " +
                   std::to_string(views) + " --size " + sz) == 0);
  REQUIRE(runQuiet("som " + data.string()) == 0);
  REQUIRE(runQuiet("supervise " + data.string()) == 0);
  REQUIRE(runQuiet("fit " + data.string() + " -o " + run.string() + " --steps " + std::to_string(steps) + " --fields") == 0);
  return run;
}

// `splatrel serve RUN --port 0` in the background; the port from its "serving ... at http://127.0.0.1:PORT/" line.
struct Server {
  pid_t pid = -1;
  int port = 0;
  std::string firstLines;
  int exitCode = -1;  // when it exited by itself (a port in use)
  explicit Server(const fs::path& run, const std::string& portArg = "0", bool expectServing = true) {
    int fds[2];
    REQUIRE(pipe(fds) == 0);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 1);
    posix_spawn_file_actions_adddup2(&fa, fds[1], 2);
    posix_spawn_file_actions_addclose(&fa, fds[0]);
    const std::string bin = SPLATREL_BINARY, runs = run.string();
    std::vector<char*> argv = {const_cast<char*>(bin.c_str()), const_cast<char*>("serve"),         const_cast<char*>(runs.c_str()),
                               const_cast<char*>("--port"),    const_cast<char*>(portArg.c_str()), nullptr};
    REQUIRE(posix_spawn(&pid, bin.c_str(), &fa, nullptr, argv.data(), environ) == 0);
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    FILE* out = fdopen(fds[0], "r");
    char line[1024];
    while (port == 0 && std::fgets(line, sizeof line, out)) {
      firstLines += line;
      const char* at = std::strstr(line, "http://127.0.0.1:");
      if (at) port = std::atoi(at + std::strlen("http://127.0.0.1:"));
    }
    std::thread([out] {  // keep draining its output
      char buf[1024];
      while (std::fgets(buf, sizeof buf, out)) {}
      std::fclose(out);
    })
        .detach();
    INFO(firstLines);
    if (!expectServing) {
      int st = 0;
      waitpid(pid, &st, 0);
      pid = -1;
      exitCode = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
      return;
    }
    REQUIRE(port > 0);
  }
  // SIGTERM: the server stops and exits 0.
  int stop() {
    kill(pid, SIGTERM);
    int st = 0;
    waitpid(pid, &st, 0);
    pid = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }
  ~Server() {
    if (pid > 0) stop();
  }
};

struct Reply {
  long status = 0;
  std::string body, type;
};
size_t sink(char* p, size_t s, size_t n, void* u) {
  static_cast<std::string*>(u)->append(p, s * n);
  return s * n;
}
Reply request(int port, const std::string& method, const std::string& path, const std::string& body = "", bool rawPath = false,
              const std::vector<std::string>& headers = {"Content-Type: application/json"}) {
  CURL* c = curl_easy_init();
  Reply r;
  const std::string url = "http://127.0.0.1:" + std::to_string(port) + path;
  curl_easy_setopt(c, CURLOPT_URL, url.c_str());
  if (rawPath) curl_easy_setopt(c, CURLOPT_PATH_AS_IS, 1L);  // send "../" as it is
  curl_easy_setopt(c, CURLOPT_CUSTOMREQUEST, method.c_str());
  if (!body.empty() || method == "POST") {
    curl_easy_setopt(c, CURLOPT_POSTFIELDS, body.c_str());
    curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE, long(body.size()));
  }
  curl_slist* list = nullptr;
  for (const auto& h : headers) list = curl_slist_append(list, h.c_str());
  curl_easy_setopt(c, CURLOPT_HTTPHEADER, list);
  curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, sink);
  curl_easy_setopt(c, CURLOPT_WRITEDATA, &r.body);
  curl_easy_setopt(c, CURLOPT_TIMEOUT, 60L);
  if (curl_easy_perform(c) == CURLE_OK) {
    curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &r.status);
    char* t = nullptr;
    curl_easy_getinfo(c, CURLINFO_CONTENT_TYPE, &t);
    if (t) r.type = t;
  }
  curl_easy_cleanup(c);
  curl_slist_free_all(list);
  return r;
}

// The hostile cases of docs/viewer.md's threat model against the real server (issue 29): each bounded in count and time.
void hostileTransport(const Server& s, const fs::path& run, const fs::path& dir) {
  namespace rh = splatrel::test::rawhttp;
  const std::string host = "127.0.0.1:" + std::to_string(s.port), pid = std::to_string(s.pid);
  // 500 ranges on the point cloud: 416, and the server's memory does not grow.
  std::string ranges = "bytes=0-10241432";
  for (int k = 1; k < 500; ++k) ranges += ",0-10241432";
  const long rss0 = rh::residentKb(pid);
  for (int k = 0; k < 10; ++k)
    CHECK(rh::statusOf(rh::roundTrip(s.port, rh::get("/run/point_cloud.ply", "Range: " + ranges + "\r\n", host))) == 416);
  const long grown = rh::residentKb(pid) - rss0;
  WARN("server resident growth after 10 multi-range requests: " << grown << " kB");
  CHECK(grown < 50 * 1024);
  const std::string one = rh::roundTrip(s.port, rh::get("/run/point_cloud.ply", "Range: bytes=0-2\r\n", host));
  CHECK(rh::statusOf(one) == 206);
  CHECK(one.substr(one.size() - 3) == "ply");
  // Chunked and length-less POSTs: refused from the head, no body read.
  CHECK(rh::statusOf(rh::roundTrip(s.port, "POST /api/render HTTP/1.1\r\nHost: " + host +
                                               "\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n")) == 411);
  CHECK(rh::statusOf(rh::roundTrip(s.port, "POST /api/render HTTP/1.1\r\nHost: " + host + "\r\nContent-Type: application/json\r\n\r\n")) ==
        411);
  // Run files: a hard link and a symlink are not served; HTML is served sandboxed, never as an active page.
  std::ofstream(dir / "secret.json") << "{\"outside\": \"outside the run\"}";
  fs::create_hard_link(dir / "secret.json", run / "linked.json");
  CHECK(rh::statusOf(rh::roundTrip(s.port, rh::get("/run/linked.json", "", host))) == 404);
  std::ofstream(run / "page.html") << "<script>fetch('/api/info')</script>";
  const std::string html = rh::roundTrip(s.port, rh::get("/run/page.html", "", host));
  CHECK(rh::statusOf(html) == 200);
  CHECK(html.find("Content-Security-Policy: sandbox") != std::string::npos);
  // A symlink swapped in and out under 500 requests: never the outside file.
  {
    std::ofstream(run / "inside.json") << "{\"inside\": 1}";
    fs::create_symlink(dir / "secret.json", run / "out.link");
    std::atomic<bool> stop{false};
    std::thread swapper([&] {
      for (int k = 0; !stop; ++k) {
        fs::copy_file(run / "inside.json", run / "swap.tmp", fs::copy_options::overwrite_existing);
        fs::rename(run / "swap.tmp", run / "swap.json");
        std::this_thread::sleep_for(std::chrono::microseconds(300));
        fs::copy_symlink(run / "out.link", run / "swap.lnk");
        fs::rename(run / "swap.lnk", run / "swap.json");
        std::this_thread::sleep_for(std::chrono::microseconds(300));
      }
    });
    int served = 0, leaked = 0;
    for (int k = 0; k < 500; ++k) {
      const std::string r = rh::roundTrip(s.port, rh::get("/run/swap.json", "", host));
      served += rh::statusOf(r) == 200;
      leaked += r.find("outside the run") != std::string::npos;
    }
    stop = true;
    swapper.join();
    WARN("symlink swap: served the inside file " << served << " times of 500, the outside one " << leaked);
    CHECK(leaked == 0);
    CHECK(served > 0);
  }
  // 8 trickling and 200 idle connections held: 20 normal queries in a row, each within 1 s.
  {
    std::vector<int> idle, trickle;
    for (int k = 0; k < 200; ++k) idle.push_back(rh::connectTo(s.port));
    for (int k = 0; k < 8; ++k) trickle.push_back(rh::connectTo(s.port));
    for (int fd : trickle) rh::sendAll(fd, "G");
    std::atomic<bool> stop{false};
    std::thread trickler([&] {
      const std::string rest = rh::get("/api/info", "", host).substr(1);
      for (size_t i = 0; i < rest.size() && !stop; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        for (int fd : trickle) ::send(fd, &rest[i], 1, MSG_NOSIGNAL);
      }
    });
    const std::string body = R"({"view": 0, "object": "table"})";
    const std::string query = "POST /api/query HTTP/1.1\r\nHost: " + host +
                              "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
    double worst = 0;
    int ok = 0;
    for (int k = 0; k < 20; ++k) {
      const auto t0 = rh::Clock::now();
      ok += rh::statusOf(rh::roundTrip(s.port, query, 3000)) == 200;
      worst = std::max(worst, rh::msSince(t0));
    }
    stop = true;
    trickler.join();
    for (int fd : idle) ::close(fd);
    for (int fd : trickle) ::close(fd);
    WARN("worst of 20 object queries with 8 trickling and 200 idle connections: " << worst << " ms");
    CHECK(ok == 20);
    CHECK(worst < 1000);
  }
  // A second server on the port exits non-zero naming it; --port must be an integer.
  Server second(run, std::to_string(s.port), false);
  INFO(second.firstLines);
  CHECK(second.exitCode != 0);
  CHECK(second.firstLines.find("port " + std::to_string(s.port)) != std::string::npos);
  CHECK(second.firstLines.find("in use") != std::string::npos);
  Server empty(run, "", false);
  CHECK(empty.exitCode != 0);
  CHECK(empty.firstLines.find("--port") != std::string::npos);
  CHECK(request(s.port, "GET", "/api/info").status == 200);
}
}  // namespace

TEST_CASE("serve: the API answers and refuses bad requests with clear 4xx, 200 of them at once, never a file outside the run",
          "[viewer][slow]") {
  curl_global_init(CURL_GLOBAL_DEFAULT);
  const fs::path dir = splatrel::test::freshTempDir("serve_api");
  const fs::path run = fittedRun(dir, 8, 48, 60);
  std::ofstream(dir / "secret.txt") << "outside the run";
  Server s(run);
  INFO(s.firstLines);
  CHECK(s.firstLines.find("http://127.0.0.1:") != std::string::npos);  // loopback unless told otherwise
  // The page and its assets.
  Reply page = request(s.port, "GET", "/");
  CHECK(page.status == 200);
  CHECK(page.body.find("viewer.js") != std::string::npos);
  CHECK(request(s.port, "GET", "/viewer.js").status == 200);
  // info, render, anchor, query, graph, highlight, segment.
  Reply info = request(s.port, "GET", "/api/info");
  REQUIRE(info.status == 200);
  const json ij = json::parse(info.body);
  CHECK(ij["field"] == true);
  CHECK(ij["views"].size() == 8);
  Reply frame = request(s.port, "POST", "/api/render", R"({"view": 0, "width": 96})");
  CHECK(frame.status == 200);
  CHECK(frame.type == "image/jpeg");
  CHECK(frame.body.size() > 500);
  Reply png = request(s.port, "POST", "/api/render", R"({"view": 1, "format": "png"})");
  CHECK(png.type == "image/png");
  CHECK(png.body.substr(1, 3) == "PNG");
  Reply anchor = request(s.port, "POST", "/api/anchor", R"({"view": 0, "object": "table"})");
  REQUIRE(anchor.status == 200);
  const json aj = json::parse(anchor.body);
  const std::string click = "[" + std::to_string(aj["x"].get<int>()) + "," + std::to_string(aj["y"].get<int>()) + "]";
  Reply q = request(s.port, "POST", "/api/query", R"({"view": 0, "click": )" + click + R"(, "relation": "standing on"})");
  INFO(q.body.substr(0, 300));
  REQUIRE(q.status == 200);
  const json qj = json::parse(q.body);
  CHECK(qj["image"].get<std::string>().rfind("data:image/png;base64,", 0) == 0);
  CHECK(qj["top"].size() >= 1);
  CHECK(request(s.port, "POST", "/api/query", R"({"view": 0, "object": "table"})").status == 200);
  Reply g = request(s.port, "GET", "/api/graph");
  REQUIRE(g.status == 200);
  CHECK(json::parse(g.body)["nodes"].size() >= 2);
  CHECK(request(s.port, "POST", "/api/highlight", R"({"view": 0, "instance": 1})").status == 200);
  Reply seg = request(s.port, "POST", "/api/segment", R"({"view": 0, "text": "the cup standing on the table"})");
  CHECK(seg.status == 200);
  CHECK(request(s.port, "GET", "/run/config.json").status == 200);
  // Bad requests: each a 4xx with a JSON error naming what is wrong.
  struct Bad {
    std::string method, path, body;
    long status;
    std::string says;
    bool raw = false;
    std::vector<std::string> headers = {"Content-Type: application/json"};
  };
  const std::string big(300 * 1024, 'x');
  const std::vector<Bad> bad = {
      {"POST", "/api/render", big, 413, "too large"},
      {"POST", "/api/render", "{not json", 400, "not JSON"},
      {"POST", "/api/render", "[1, 2]", 400, "JSON object"},
      {"POST", "/api/render", R"({"view": 999})", 404, "no train view 999"},
      {"POST", "/api/render", R"({"view": "zero"})", 400, "'view' must be an integer"},
      {"POST", "/api/render", R"({"view": 0, "width": 100000})", 400, "'width' must be an integer in 16..1024"},
      {"POST", "/api/render", R"({"camera": {"w": 64, "h": 64, "fl_x": 50}})", 400, "transform_matrix"},
      {"POST", "/api/render",
       R"({"camera": {"w": 5000, "h": 5000, "fl_x": 50, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,3],[0,0,0,1]]}})", 400, "1024"},
      {"POST", "/api/render",
       R"({"camera": {"w": 64, "h": 64, "fl_x": 50, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,1e300],[0,0,0,1]]}})", 400,
       "non-finite"},
      {"POST", "/api/query", R"({"view": 0, "click": [1, 2, 3], "relation": "on"})", 400, "'click' must be [x, y]"},
      {"POST", "/api/query", R"({"view": 0, "click": [-5, 2], "relation": "on"})", 400, "outside"},
      {"POST", "/api/query", R"({"view": 0})", 400, "give 'relation'"},
      {"POST", "/api/highlight", R"({"view": 0, "instance": 100000})", 404, "no instance"},
      {"POST", "/api/highlight", R"({"view": 0, "instance": 4294967297})", 400, "'instance' must be an integer in"},
      {"POST", "/api/highlight", R"({"view": 0, "instance": 18446744073709551615})", 400, "'instance' must be an integer in"},
      {"POST", "/api/query", R"({"view": 0, "click": [1e308, 2], "relation": "on"})", 400, "'click'"},
      {"POST", "/api/render", R"({"view": 0})", 415, "application/json", false, {"Content-Type: text/plain"}},
      {"POST", "/api/render", R"({"view": 0})", 403, "DNS rebinding", false, {"Content-Type: application/json", "Host: evil.example"}},
      {"GET", "/run/config.json", "", 403, "DNS rebinding", false, {"Host: evil.example"}},
      {"GET", "/run/config.json", "", 403, "cross-origin", false, {"Origin: http://evil.example"}},
      {"GET", "/run/%ff.json", "", 400, "UTF-8"},
      {"POST", "/api/segment", R"({"view": 0, "text": "  "})", 400, "'text'"},
      {"POST", "/api/anchor", R"({"view": 0, "object": "unicorn"})", 404, "no object 'unicorn'"},
      {"GET", "/api/nothing", "", 404, "no such route"},
      {"DELETE", "/api/info", "", 404, "no such route"},
      {"GET", "/run/../secret.txt", "", 400, "", true},
      {"GET", "/run/%2e%2e/secret.txt", "", 400, "'..'"},
      {"GET", "/run/..%2fsecret.txt", "", 400, "'..'"},
      {"GET", "/run/point_cloud.ply.bak", "", 404, "no such file"},
      {"GET", "/../../etc/passwd", "", 404, "", true},
  };
  for (const auto& b : bad) {
    const Reply r = request(s.port, b.method, b.path, b.body, b.raw, b.headers);
    INFO(b.method << " " << b.path << " " << b.body.substr(0, 80) << " -> " << r.status << " " << r.body.substr(0, 200));
    CHECK(r.status == b.status);
    CHECK(r.body.find("outside the run") == std::string::npos);
    CHECK(r.body.find("root:") == std::string::npos);
    if (r.status >= 400 && r.type == "application/json") CHECK(json::parse(r.body).contains("error"));
    if (!b.says.empty()) CHECK(r.body.find(b.says) != std::string::npos);
  }
  // 200 at once, from 20 clients: every one answered with a 4xx, the server still serves afterwards.
  std::atomic<int> answered4xx{0}, other{0};
  std::vector<std::thread> clients;
  for (int t = 0; t < 20; ++t)
    clients.emplace_back([&, t] {
      for (int k = 0; k < 10; ++k) {
        const Bad& b = bad[size_t(t * 10 + k) % bad.size()];
        const Reply r = request(s.port, b.method, b.path, b.body, b.raw, b.headers);
        (r.status >= 400 && r.status < 500 ? answered4xx : other)++;
      }
    });
  for (auto& c : clients) c.join();
  CHECK(answered4xx == 200);
  CHECK(other == 0);
  CHECK(request(s.port, "GET", "/api/info").status == 200);
  hostileTransport(s, run, dir);
  CHECK(s.stop() == 0);
  fs::remove_all(dir);
}

TEST_CASE("serve: the page in headless Chromium shows the relevancy of a clicked object hot over its ground truth",
          "[viewer][browser][slow]") {
  const fs::path script = fs::path(SPLATREL_SOURCE_DIR) / "tests/browser/viewer_test.mjs";
  const char* chromiumEnv = std::getenv("CHROMIUM");
  const std::string chromium = chromiumEnv ? chromiumEnv : "/usr/bin/chromium";
  if (!fs::exists(chromium) || !fs::exists(fs::path(SPLATREL_SOURCE_DIR) / "tests/browser/node_modules/puppeteer-core") ||
      std::system("node --version > /dev/null 2>&1") != 0) {
    // The suite's command (tools/setup_and_test.sh) installs them and sets SPLATREL_REQUIRE_BROWSER: there a skip fails.
    const bool required = std::getenv("SPLATREL_REQUIRE_BROWSER") != nullptr;
    if (required) FAIL("SPLATREL_REQUIRE_BROWSER is set but chromium, node or tests/browser/node_modules is missing");
    WARN("skipped: needs Debian's chromium, node and `npm ci` in tests/browser (tools/setup_and_test.sh installs them)");
    return;
  }
  curl_global_init(CURL_GLOBAL_DEFAULT);
  const fs::path dir = splatrel::test::freshTempDir("serve_browser");
  const fs::path run = fittedRun(dir, 24, 128, 700);
  Server s(run);
  // The train view that shows the lamp largest; its most interior pixel, at the page's 512-pixel frame.
  int best = -1, bestPixels = 0, ax = 0, ay = 0, w = 0;
  for (int v = 0; v < 21; ++v) {
    const Reply a = request(s.port, "POST", "/api/anchor", R"({"view": )" + std::to_string(v) + R"(, "object": "lamp"})");
    if (a.status != 200) continue;
    const json j = json::parse(a.body);
    if (j["pixels"].get<int>() > bestPixels) bestPixels = j["pixels"], best = v, ax = j["x"], ay = j["y"], w = j["width"];
  }
  REQUIRE(best >= 0);
  const json info = json::parse(request(s.port, "GET", "/api/info").body);
  std::string name;
  for (const auto& v : info["views"])
    if (v["split"] == "train" && v["view"] == best) name = v["name"];
  const float f = 512.0f / float(w);
  const int cx = int((ax + 0.5f) * f), cy = int((ay + 0.5f) * f);
  const fs::path shot = dir / "viewer_frame.png", pageShot = dir / "viewer_page.png";
  const std::string cmd = "cd " + (fs::path(SPLATREL_SOURCE_DIR) / "tests/browser").string() + " && CHROMIUM=" + chromium + " node " +
                          script.string() + " --url http://127.0.0.1:" + std::to_string(s.port) + "/ --view train:" + std::to_string(best) +
                          " --click " + std::to_string(cx) + "," + std::to_string(cy) + " --relation 'standing on' --out " + shot.string() +
                          " --page " + pageShot.string() + " 2>&1";
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  REQUIRE(p);
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int code = pclose(p);
  INFO(out);
  REQUIRE(WIFEXITED(code));
  REQUIRE(WEXITSTATUS(code) == 0);
  const json r = json::parse(out.substr(out.rfind("\n{") == std::string::npos ? 0 : out.rfind("\n{") + 1));
  CHECK(r["errors"].empty());
  CHECK(r["clicked"] == "lamp");
  // The screenshot's heat: gray pixels are 0, colored ones the relevancy their viridis color stands for.
  int W = 0, H = 0, C = 0;
  const Image img = loadImage(shot.string());
  W = img.width, H = img.height, C = img.channels;
  REQUIRE(W == 512);
  std::vector<glm::vec3> lut;
  for (int k = 0; k <= 64; ++k) lut.push_back(glm::mix(glm::vec3(0.2f), splatrel::viridis(k / 64.0f), 0.85f));
  // Ground truth: what the lamp stands on (the table), from the view's instance map at 128 pixels.
  int iw = 0, ih = 0, ic = 0;
  const std::vector<uint16_t> inst = loadPng16((run.parent_path() / "data/instances" / name).string(), &iw, &ih, &ic);
  REQUIRE(iw == w);
  const json objects = json::parse(std::ifstream(run.parent_path() / "data/objects.json"));
  std::map<std::string, int> id;
  for (const auto& o : objects["objects"]) id[o["name"]] = o["id"];
  double in = 0, outside = 0;
  size_t nIn = 0, nOut = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const glm::vec3 c(img.at(x, y, 0), img.at(x, y, 1 % C), img.at(x, y, 2 % C));
      float heat = 0;
      if (std::max({c.r, c.g, c.b}) - std::min({c.r, c.g, c.b}) > 0.08f) {
        int bestK = 0;
        float bestD = 1e9f;
        for (int k = 0; k < int(lut.size()); ++k) {
          const float d = glm::length(lut[size_t(k)] - c);
          if (d < bestD) bestD = d, bestK = k;
        }
        heat = 0.5f + 0.5f * bestK / 64.0f;
      }
      const uint16_t o = inst[size_t(std::min(ih - 1, int(y / f))) * iw + size_t(std::min(iw - 1, int(x / f)))];
      if (o == id["lamp"]) continue;
      if (o == id["table"]) in += heat, ++nIn;
      else outside += heat, ++nOut;
    }
  const double meanIn = in / std::max<size_t>(nIn, 1), meanOut = outside / std::max<size_t>(nOut, 1);
  WARN("browser: first frame " << r["firstFrameMs"] << " ms; click -> relevancy on screen " << r["clickMs"] << " ms at 512x512 (server "
                               << r["serverMs"] << " ms); mean heat over the table " << meanIn << " (" << nIn << " px), elsewhere "
                               << meanOut << "; screenshot " << pageShot.string());
  CHECK(nIn > 1000);
  CHECK(meanIn >= 0.35);
  CHECK(meanIn >= 3.0 * meanOut);
  // Kept as the test's artifact.
  const fs::path artifacts = fs::path(SPLATREL_BINARY).parent_path() / "test_artifacts";
  fs::create_directories(artifacts);
  fs::copy_file(pageShot, artifacts / "viewer_page.png", fs::copy_options::overwrite_existing);
  fs::copy_file(shot, artifacts / "viewer_frame.png", fs::copy_options::overwrite_existing);
  CHECK(s.stop() == 0);
  fs::remove_all(dir);
}
