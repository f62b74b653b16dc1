#pragma once
// A small HTTP(S) client (libcurl) for the LLM and embedding endpoints: JSON POST, timeouts, bearer keys.
#include <string>
#include <vector>

namespace splatrel {

// The outcome of one HTTP request: status 0 with `error` set when no response came (refused, timed out).
struct HttpResponse {
  long status = 0;
  std::string body, error;
  bool ok() const { return status >= 200 && status < 300; }
  // Worth trying again: no response, 408, 429 or a 5xx.
  bool retryable() const { return status == 0 || status == 408 || status == 429 || status >= 500; }
};

// POSTs a JSON body with libcurl (TLS, proxies and redirects as libcurl does them). Never throws.
HttpResponse httpPostJson(const std::string& url, const std::string& jsonBody, const std::vector<std::string>& headers,
                          double timeoutSeconds);

// POSTs with retries: up to `attempts` tries while the response is retryable, sleeping base, 2 base, 4 base, ...
HttpResponse httpPostJsonWithRetry(const std::string& url, const std::string& jsonBody, const std::vector<std::string>& headers,
                                   double timeoutSeconds, int attempts, double backoffBaseSeconds, int* triesUsed = nullptr);

// "Authorization: Bearer KEY" for a non-empty key; nothing otherwise (local servers need none). The key comes from
// the caller: the CLI reads it from the environment (tools/environment.h), the fields layer reads none.
std::vector<std::string> bearerHeader(const std::string& apiKey);

}  // namespace splatrel
