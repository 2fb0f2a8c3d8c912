// Minimal HTTP/1.1 POST client over POSIX sockets (see http_client.hpp). Name resolution uses
// getaddrinfo, which is not covered by the deadline (instant for numeric addresses and
// "localhost"; local LLM endpoints are the intended use).
#include "http_client.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstring>

namespace semsafe::semantics::detail {

bool parse_http_url(const std::string& url, HttpUrl& out, std::string& message) {
  const std::string scheme = "http://";
  if (url.rfind("https://", 0) == 0) {
    message = "https is not supported by the built-in client: run a local TLS proxy and use its http:// address";
    return false;
  }
  if (url.rfind(scheme, 0) != 0) {
    message = "endpoint must start with http://";
    return false;
  }
  std::string rest = url.substr(scheme.size());
  const auto slash = rest.find('/');
  std::string hostport = rest.substr(0, slash);
  out.path = slash == std::string::npos ? "/" : rest.substr(slash);
  if (hostport.empty()) {
    message = "endpoint has no host";
    return false;
  }
  if (hostport.front() == '[') {  // [ipv6]:port
    const auto close = hostport.find(']');
    if (close == std::string::npos) {
      message = "unterminated IPv6 address";
      return false;
    }
    out.host = hostport.substr(1, close - 1);
    if (close + 1 < hostport.size()) {
      if (hostport[close + 1] != ':') {
        message = "bad port";
        return false;
      }
      out.port = hostport.substr(close + 2);
    }
  } else {
    const auto colon = hostport.rfind(':');
    out.host = hostport.substr(0, colon);
    if (colon != std::string::npos) out.port = hostport.substr(colon + 1);
  }
  if (out.host.empty() || out.port.empty() || out.port.size() > 5 ||
      !std::all_of(out.port.begin(), out.port.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }) ||
      std::stoi(out.port) < 1 || std::stoi(out.port) > 65535) {
    message = "bad host or port in \"" + url + "\"";
    return false;
  }
  return true;
}

namespace {

using Clock = std::chrono::steady_clock;

int ms_left(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left <= 0 ? 0 : static_cast<int>(std::min<long long>(left, 1 << 30));
}

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Waits for `events` on fd until the deadline. Returns 1 ready, 0 timeout, -1 error.
int wait_fd(int fd, short events, Clock::time_point deadline) {
  for (;;) {
    pollfd p{fd, events, 0};
    const int r = ::poll(&p, 1, ms_left(deadline));
    if (r > 0) return 1;
    if (r == 0) return 0;
    if (errno != EINTR) return -1;
  }
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Decodes a chunked body; false when incomplete or malformed (sets `bad` for malformed).
bool dechunk(const std::string& in, std::string& out, bool& bad) {
  out.clear();
  std::size_t pos = 0;
  for (;;) {
    const auto eol = in.find("\r\n", pos);
    if (eol == std::string::npos) return false;
    std::size_t size = 0;
    const std::string line = in.substr(pos, eol - pos);
    std::size_t k = 0;
    for (; k < line.size() && std::isxdigit(static_cast<unsigned char>(line[k])); ++k) {
      if (size > (std::size_t{1} << 40)) {
        bad = true;
        return false;
      }
      size = size * 16 + static_cast<std::size_t>(std::stoi(std::string(1, line[k]), nullptr, 16));
    }
    if (k == 0) {
      bad = true;
      return false;
    }
    pos = eol + 2;
    if (size == 0) return true;  // trailers ignored
    if (in.size() < pos + size + 2) return false;
    out.append(in, pos, size);
    pos += size + 2;
  }
}

}  // namespace

HttpResponse http_post(const HttpUrl& url, const std::string& body, const std::string& content_type,
                       const std::string& extra_headers, double timeout_s, std::size_t max_bytes) {
  HttpResponse res;
  const auto deadline = Clock::now() + std::chrono::microseconds(static_cast<long long>(std::max(timeout_s, 0.0) * 1e6));
  addrinfo hints{};  // value-initialised: ai_family 0 accepts any address family (IPv4 or IPv6)
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* ai = nullptr;
  if (const int rc = ::getaddrinfo(url.host.c_str(), url.port.c_str(), &hints, &ai); rc != 0) {
    res.error = HttpError::kConnect;
    res.message = "cannot resolve \"" + url.host + "\": " + ::gai_strerror(rc);
    return res;
  }
  Fd sock;
  std::string last_error = "no address";
  bool timed_out = false;
  for (addrinfo* p = ai; p && sock.fd < 0; p = p->ai_next) {
    const int fd = ::socket(p->ai_family, p->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, p->ai_protocol);
    if (fd < 0) {
      last_error = std::strerror(errno);
      continue;
    }
    if (::connect(fd, p->ai_addr, p->ai_addrlen) == 0) {
      sock.fd = fd;
      break;
    }
    if (errno == EINPROGRESS) {
      const int w = wait_fd(fd, POLLOUT, deadline);
      if (w == 1) {
        int err = 0;
        socklen_t len = sizeof err;
        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
        if (err == 0) {
          sock.fd = fd;
          break;
        }
        last_error = std::strerror(err);
      } else if (w == 0) {
        timed_out = true;
        last_error = "connect timed out";
      } else {
        last_error = std::strerror(errno);
      }
    } else {
      last_error = std::strerror(errno);
    }
    ::close(fd);
  }
  ::freeaddrinfo(ai);
  if (sock.fd < 0) {
    res.error = timed_out ? HttpError::kTimeout : HttpError::kConnect;
    res.message = "cannot connect to " + url.host + ":" + url.port + ": " + last_error;
    return res;
  }

  std::string req = "POST " + url.path + " HTTP/1.1\r\nHost: " + url.host + ":" + url.port + "\r\nContent-Type: " + content_type +
                    "\r\nAccept: application/json\r\nConnection: close\r\nContent-Length: " + std::to_string(body.size()) + "\r\n" +
                    extra_headers + "\r\n" + body;
  std::size_t sent = 0;
  while (sent < req.size()) {
    const ssize_t n = ::send(sock.fd, req.data() + sent, req.size() - sent, MSG_NOSIGNAL);
    if (n > 0) {
      sent += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
      const int w = wait_fd(sock.fd, POLLOUT, deadline);
      if (w == 0) {
        res.error = HttpError::kTimeout;
        res.message = "timed out sending the request";
        return res;
      }
      if (w < 0) break;
      continue;
    }
    res.error = HttpError::kConnect;
    res.message = std::string("send failed: ") + std::strerror(errno);
    return res;
  }

  std::string in;
  std::size_t header_end = std::string::npos;
  long long content_length = -1;
  bool chunked = false;
  char buf[8192];
  for (;;) {
    if (header_end != std::string::npos) {
      const std::string raw = in.substr(header_end);
      if (chunked) {
        bool bad = false;
        if (dechunk(raw, res.body, bad)) return res;
        if (bad) {
          res.error = HttpError::kMalformed;
          res.message = "malformed chunked body";
          return res;
        }
      } else if (content_length >= 0 && raw.size() >= static_cast<std::size_t>(content_length)) {
        res.body = raw.substr(0, static_cast<std::size_t>(content_length));
        return res;
      }
    }
    const int w = wait_fd(sock.fd, POLLIN, deadline);
    if (w == 0) {
      res.error = HttpError::kTimeout;
      res.message = "timed out waiting for the answer (" + std::to_string(in.size()) + " bytes received)";
      return res;
    }
    const ssize_t n = ::recv(sock.fd, buf, sizeof buf, 0);
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) continue;
      res.error = HttpError::kConnect;
      res.message = std::string("receive failed: ") + std::strerror(errno);
      return res;
    }
    if (n == 0) {  // peer closed
      if (header_end == std::string::npos) {
        res.error = HttpError::kMalformed;
        res.message = in.empty() ? "connection closed without an answer" : "connection closed inside the HTTP header";
        return res;
      }
      if (chunked || content_length >= 0) {
        res.error = HttpError::kMalformed;
        res.message = "connection closed before the body was complete";
        return res;
      }
      res.body = in.substr(header_end);
      return res;
    }
    in.append(buf, static_cast<std::size_t>(n));
    if (in.size() > max_bytes) {
      res.error = HttpError::kTooLarge;
      res.message = "answer larger than " + std::to_string(max_bytes) + " bytes";
      return res;
    }
    if (header_end == std::string::npos) {
      const auto e = in.find("\r\n\r\n");
      if (e == std::string::npos) {
        if (in.size() > 65536) {
          res.error = HttpError::kMalformed;
          res.message = "HTTP header larger than 64 KiB";
          return res;
        }
        continue;
      }
      header_end = e + 4;
      const std::string head = in.substr(0, e);
      if (head.rfind("HTTP/1.", 0) != 0 || head.size() < 12) {
        res.error = HttpError::kMalformed;
        res.message = "not an HTTP response";
        return res;
      }
      try {
        res.status = std::stoi(head.substr(9, 3));
      } catch (...) {
        res.error = HttpError::kMalformed;
        res.message = "bad HTTP status line";
        return res;
      }
      std::size_t pos = head.find("\r\n");
      while (pos != std::string::npos) {
        const std::size_t next = head.find("\r\n", pos + 2);
        const std::string line = head.substr(pos + 2, next == std::string::npos ? std::string::npos : next - pos - 2);
        const auto colon = line.find(':');
        if (colon != std::string::npos) {
          const std::string key = lower(line.substr(0, colon));
          std::string value = line.substr(colon + 1);
          value.erase(0, value.find_first_not_of(" \t"));
          if (key == "content-length") {
            try {
              content_length = std::stoll(value);
            } catch (...) {
              content_length = -2;
            }
            if (content_length < 0) {
              res.error = HttpError::kMalformed;
              res.message = "bad Content-Length";
              return res;
            }
          } else if (key == "transfer-encoding" && lower(value).find("chunked") != std::string::npos) {
            chunked = true;
          }
        }
        pos = next;
      }
    }
  }
}

}  // namespace semsafe::semantics::detail
