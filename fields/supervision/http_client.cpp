#include "fields/supervision/http_client.h"

#include <curl/curl.h>

#include <chrono>
#include <cstdlib>
#include <mutex>
#include <thread>

namespace splatrel {

namespace {
size_t appendBody(char* data, size_t size, size_t n, void* user) {
  static_cast<std::string*>(user)->append(data, size * n);
  return size * n;
}
void globalInit() {
  static std::once_flag once;
  std::call_once(once, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
}
}  // namespace

HttpResponse httpPostJson(const std::string& url, const std::string& jsonBody, const std::vector<std::string>& headers,
                          double timeoutSeconds) {
  globalInit();
  HttpResponse r;
  CURL* c = curl_easy_init();
  if (!c) {
    r.error = "curl_easy_init failed";
    return r;
  }
  curl_slist* hs = curl_slist_append(nullptr, "Content-Type: application/json");
  for (const auto& h : headers) hs = curl_slist_append(hs, h.c_str());
  char err[CURL_ERROR_SIZE] = {0};
  curl_easy_setopt(c, CURLOPT_URL, url.c_str());
  curl_easy_setopt(c, CURLOPT_POST, 1L);
  curl_easy_setopt(c, CURLOPT_POSTFIELDS, jsonBody.data());
  curl_easy_setopt(c, CURLOPT_POSTFIELDSIZE_LARGE, curl_off_t(jsonBody.size()));
  curl_easy_setopt(c, CURLOPT_HTTPHEADER, hs);
  curl_easy_setopt(c, CURLOPT_WRITEFUNCTION, appendBody);
  curl_easy_setopt(c, CURLOPT_WRITEDATA, &r.body);
  curl_easy_setopt(c, CURLOPT_ERRORBUFFER, err);
  curl_easy_setopt(c, CURLOPT_TIMEOUT_MS, long(timeoutSeconds * 1000));
  curl_easy_setopt(c, CURLOPT_CONNECTTIMEOUT_MS, long(std::min(timeoutSeconds, 10.0) * 1000));
  curl_easy_setopt(c, CURLOPT_FOLLOWLOCATION, 1L);
  curl_easy_setopt(c, CURLOPT_NOSIGNAL, 1L);
  CURLcode rc = curl_easy_perform(c);
  if (rc != CURLE_OK) {
    r.status = 0;
    r.error = err[0] ? err : curl_easy_strerror(rc);
  } else {
    curl_easy_getinfo(c, CURLINFO_RESPONSE_CODE, &r.status);
  }
  curl_slist_free_all(hs);
  curl_easy_cleanup(c);
  return r;
}

HttpResponse httpPostJsonWithRetry(const std::string& url, const std::string& jsonBody, const std::vector<std::string>& headers,
                                   double timeoutSeconds, int attempts, double backoffBaseSeconds, int* triesUsed) {
  HttpResponse r;
  int tries = 0;
  for (int k = 0; k < std::max(1, attempts); ++k) {
    if (k > 0) std::this_thread::sleep_for(std::chrono::duration<double>(backoffBaseSeconds * double(1 << (k - 1))));
    r = httpPostJson(url, jsonBody, headers, timeoutSeconds);
    ++tries;
    if (!r.retryable()) break;
  }
  if (triesUsed) *triesUsed = tries;
  return r;
}

std::vector<std::string> bearerHeader(const std::string& apiKey) {
  if (apiKey.empty()) return {};
  return {"Authorization: Bearer " + apiKey};
}

}  // namespace splatrel
