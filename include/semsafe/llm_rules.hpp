#pragma once
// semsafe::semantics — optional LLM rule inference through an OpenAI-compatible chat-completions
// endpoint (POST <base>/v1/chat/completions; body {"model", "messages", "temperature"}; the answer
// is read from choices[0].message.content).
//
// The client speaks plain HTTP/1.1 over POSIX sockets (no libcurl, no TLS): that is what local LLM
// servers (llama.cpp server, vLLM, Ollama's OpenAI endpoint, LM Studio) and the test's fake
// endpoint offer, and it keeps the core free of a link-time network dependency. For an https
// endpoint run a local TLS-terminating proxy (e.g. `socat`, `stunnel`, nginx) and point the client
// at its http:// address; https:// URLs are rejected with kInvalidEndpoint.
//
// The answer must be ONE "semsafe.rules/1" JSON document (optionally inside a single ``` code
// fence; nothing else around it). It is validated with parse_rules against the scene and the cell
// (unknown objects, arms, links, fields, out-of-range parameters are errors) and REJECTED WHOLE if
// any part is invalid: the result then carries no rules at all. Because merging never relaxes
// (rules.hpp), an accepted LLM answer can only add constraints.
//
// Run it off the control thread (it blocks for up to attempts × timeout_s); infer_rules_llm_async
// does that with std::async. Thread-safety: re-entrant; no global state (SIGPIPE is avoided with
// MSG_NOSIGNAL). Allocates.
#include <future>
#include <string>

#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"

namespace semsafe::semantics {

struct LlmSettings {
  // Base URL "http://host[:port][/prefix]"; the client POSTs to <base>/v1/chat/completions unless
  // the URL already ends in /chat/completions.
  std::string endpoint = "http://127.0.0.1:8080";
  std::string model = "local-model";
  std::string api_key;                 // sent as "Authorization: Bearer <key>" when not empty
  double timeout_s = 20.0;             // per attempt: connect + send + complete answer [s]
  int max_attempts = 2;                // ≥ 1; retries only on connect failure, timeout and HTTP 5xx/429
  double retry_backoff_s = 0.2;        // pause between attempts [s]
  double temperature = 0.0;
  std::size_t max_response_bytes = 1u << 20;  // larger answers are rejected (kMalformedResponse)
};

enum class LlmStatus {
  kOk = 0,
  kInvalidEndpoint,    // not an http:// URL (https needs a local proxy), bad host/port
  kConnectFailed,      // DNS failure, connection refused/reset
  kTimeout,            // no complete answer within timeout_s
  kHttpError,          // HTTP status other than 200
  kMalformedResponse,  // not HTTP, not JSON, no choices[0].message.content, too large
  kInvalidRules,       // content is not a valid semsafe.rules/1 document for this scene: rejected whole
};
// "ok", "invalid_endpoint", ... noexcept.
const char* llm_status_name(LlmStatus s) noexcept;

struct LlmResult {
  LlmStatus status = LlmStatus::kOk;
  std::string message;    // what went wrong (parse errors name the JSON path inside the answer)
  RuleSet rules;          // empty unless status == kOk
  std::string content;    // the raw choices[0].message.content (for logs), when received
  int http_status = 0;    // of the last attempt (0 = none)
  int attempts = 0;
  bool ok() const noexcept { return status == LlmStatus::kOk; }
};

// The prompt's scene summary: arms and link names, objects with id, label, attributes, world
// position and size, grasps. Deterministic. Allocates.
std::string scene_summary(const Scene& scene, const RuleContext& context);
// The chat-completions request body (JSON text) the client sends.
std::string build_chat_request(const Scene& scene, const RuleContext& context, const LlmSettings& settings);
// Validates an answer's content string as the client does (fence stripping, parse_rules with the
// scene). Exposed for tests and for users with their own transport.
LlmResult validate_llm_content(const std::string& content, const Scene& scene, const RuleContext& context,
                               const std::string& origin = "llm");

// Asks the endpoint for rules for `scene`. Never throws for network or answer problems (they are a
// status); allocation failures propagate.
LlmResult infer_rules_llm(const Scene& scene, const RuleContext& context, const LlmSettings& settings);
// The same on a std::async thread (copies its arguments).
std::future<LlmResult> infer_rules_llm_async(Scene scene, RuleContext context, LlmSettings settings);

}  // namespace semsafe::semantics
