#pragma once
// Minimal blocking HTTP/1.1 client over POSIX sockets (private to src/semantics): one POST with
// "Connection: close", an overall deadline covering connect, send and receive, Content-Length or
// chunked or read-to-close bodies, a response size cap. http:// only.
#include <cstddef>
#include <string>

namespace semsafe::semantics::detail {

struct HttpUrl {
  std::string host;
  std::string port = "80";
  std::string path = "/";
};

enum class HttpError { kNone, kBadUrl, kConnect, kTimeout, kMalformed, kTooLarge };

struct HttpResponse {
  HttpError error = HttpError::kNone;
  std::string message;
  int status = 0;
  std::string body;
};

// Parses "http://host[:port][/path]". Returns false (and a message) for anything else.
bool parse_http_url(const std::string& url, HttpUrl& out, std::string& message);

HttpResponse http_post(const HttpUrl& url, const std::string& body, const std::string& content_type,
                       const std::string& extra_headers, double timeout_s, std::size_t max_bytes);

}  // namespace semsafe::semantics::detail
