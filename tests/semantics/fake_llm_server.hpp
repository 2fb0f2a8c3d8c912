#pragma once
// An in-process fake OpenAI-compatible endpoint for the LLM tests: a listening socket on
// 127.0.0.1 with an ephemeral port and one thread that serves connections one at a time with a
// scripted handler. Always stopped by its destructor (no process to leak, no internet).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace semsafe::testing {

class FakeLlmServer {
 public:
  struct Reply {
    std::string raw;          // the full HTTP response bytes
    double delay_s = 0.0;     // sleep before answering (for timeouts)
  };
  // handler(request_index, request_body) → reply
  using Handler = std::function<Reply(int, const std::string&)>;

  explicit FakeLlmServer(Handler h) : handler_(std::move(h)) {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) throw std::runtime_error("socket");
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd_, 8) != 0) throw std::runtime_error("bind/listen");
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~FakeLlmServer() {
    stop_.store(true);
    thread_.join();
    ::close(fd_);
  }
  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  int requests() const { return requests_.load(); }
  std::vector<std::string> bodies() {
    std::lock_guard<std::mutex> l(m_);
    return bodies_;
  }
  std::vector<std::string> heads() {
    std::lock_guard<std::mutex> l(m_);
    return heads_;
  }

  static Reply json_reply(const std::string& body, int status = 200) {
    return Reply{"HTTP/1.1 " + std::to_string(status) + " X\r\nContent-Type: application/json\r\nContent-Length: " +
                     std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body,
                 0.0};
  }
  // A chat-completions answer whose choices[0].message.content is `content` (JSON-escaped here).
  static std::string completion(const std::string& content) {
    std::string esc;
    for (char c : content) {
      if (c == '"' || c == '\\') {
        esc += '\\';
        esc += c;
      } else if (c == '\n') {
        esc += "\\n";
      } else {
        esc += c;
      }
    }
    return R"({"id": "x", "object": "chat.completion", "choices": [{"index": 0, "message": {"role": "assistant", "content": ")" + esc +
           R"("}, "finish_reason": "stop"}]})";
  }

 private:
  void run() {
    int index = 0;
    while (!stop_.load()) {
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      const int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
      if (c < 0) continue;
      std::string in;
      char buf[4096];
      std::size_t need = std::string::npos;
      const auto t0 = std::chrono::steady_clock::now();
      while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(5)) {
        pollfd q{c, POLLIN, 0};
        if (::poll(&q, 1, 20) <= 0) continue;
        const ssize_t n = ::recv(c, buf, sizeof buf, 0);
        if (n <= 0) break;
        in.append(buf, static_cast<std::size_t>(n));
        const auto e = in.find("\r\n\r\n");
        if (e != std::string::npos && need == std::string::npos) {
          const auto cl = in.find("Content-Length: ");
          need = e + 4 + (cl == std::string::npos ? 0 : std::stoul(in.substr(cl + 16)));
        }
        if (need != std::string::npos && in.size() >= need) break;
      }
      const auto e = in.find("\r\n\r\n");
      const std::string head = e == std::string::npos ? in : in.substr(0, e);
      const std::string body = e == std::string::npos ? "" : in.substr(e + 4);
      {
        std::lock_guard<std::mutex> l(m_);
        heads_.push_back(head);
        bodies_.push_back(body);
      }
      ++requests_;
      const Reply r = handler_(index++, body);
      const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(r.delay_s);
      while (!stop_.load() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      std::size_t sent = 0;
      while (sent < r.raw.size()) {
        const ssize_t n = ::send(c, r.raw.data() + sent, r.raw.size() - sent, MSG_NOSIGNAL);
        if (n <= 0) break;
        sent += static_cast<std::size_t>(n);
      }
      ::shutdown(c, SHUT_WR);
      ::close(c);
    }
  }

  Handler handler_;
  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::atomic<int> requests_{0};
  std::mutex m_;
  std::vector<std::string> bodies_, heads_;
  std::thread thread_;
};

}  // namespace semsafe::testing
