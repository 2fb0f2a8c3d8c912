// LLM rule inference against an in-process fake OpenAI-compatible endpoint on 127.0.0.1:
// valid answers, answers rejected whole, garbage, slow answers (timeouts), refused connections,
// retries on HTTP 5xx, chunked bodies, oversized answers, https refusal, the async variant.
#include <gtest/gtest.h>

#include <chrono>
#include <nlohmann/json.hpp>

#include "fake_llm_server.hpp"
#include "semantics_test_util.hpp"
#include "semsafe/llm_rules.hpp"

using namespace semsafe;
using namespace semsafe::semantics;
using semsafe::testing::cell_context;
using semsafe::testing::FakeLlmServer;
using semsafe::testing::shipped_scene;

namespace {

const std::string kGoodRules = R"({"format": "semsafe.rules/1", "rules": [
  {"type": "not_above", "subject": {"arm": "ur5e", "part": "held_object"}, "object": "laptop", "margin_m": 0.1,
   "reason": "coffee must never be carried above a laptop"},
  {"type": "speed_near", "subject": {"arm": "ur10e", "part": "tool"}, "object": "phone", "radius_m": 0.3, "v_max_mps": 0.15}]})";

// Valid except the second rule, which names an object that is not in the scene.
const std::string kPartlyBadRules = R"({"format": "semsafe.rules/1", "rules": [
  {"type": "not_above", "subject": {"arm": "ur5e", "part": "held_object"}, "object": "laptop", "margin_m": 0.1},
  {"type": "keep_out", "subject": {"arm": "ur5e", "part": "tool"}, "object": "coffee_machine", "margin_m": 0.1}]})";

LlmSettings settings_for(const FakeLlmServer& srv) {
  LlmSettings s;
  s.endpoint = srv.url();
  s.model = "fake-model";
  s.timeout_s = 2.0;
  s.max_attempts = 1;
  s.retry_backoff_s = 0.01;
  return s;
}

struct Fixture : ::testing::Test {
  Scene scene = shipped_scene("table4_electronics.json");
  RuleContext ctx = cell_context();
};

using Llm = Fixture;

}  // namespace

TEST_F(Llm, ValidAnswerIsAcceptedAndMergedWithProvenance) {
  FakeLlmServer srv([](int, const std::string&) { return FakeLlmServer::json_reply(FakeLlmServer::completion(kGoodRules)); });
  LlmSettings st = settings_for(srv);
  st.api_key = "sk-test";
  const LlmResult r = infer_rules_llm(scene, ctx, st);
  ASSERT_TRUE(r.ok()) << llm_status_name(r.status) << ": " << r.message;
  EXPECT_EQ(r.http_status, 200);
  EXPECT_EQ(r.attempts, 1);
  ASSERT_EQ(r.rules.rules.size(), 2u);
  EXPECT_EQ(r.rules.rules[0].reason, "coffee must never be carried above a laptop");
  // The request: POST /v1/chat/completions with model, messages and the scene summary.
  ASSERT_EQ(srv.requests(), 1);
  const std::string head = srv.heads()[0], body = srv.bodies()[0];
  EXPECT_EQ(head.rfind("POST /v1/chat/completions HTTP/1.1", 0), 0u) << head;
  EXPECT_NE(head.find("Authorization: Bearer sk-test"), std::string::npos);
  const auto j = nlohmann::json::parse(body);
  EXPECT_EQ(j["model"], "fake-model");
  ASSERT_EQ(j["messages"].size(), 2u);
  EXPECT_EQ(j["messages"][0]["role"], "system");
  const std::string user = j["messages"][1]["content"];
  EXPECT_NE(user.find("id \"laptop\", label \"laptop\", attributes [electronic]"), std::string::npos) << user;
  EXPECT_NE(user.find("ur5e (links:"), std::string::npos);
  EXPECT_NE(user.find("holds \"starbucks_cup\""), std::string::npos);
  // Merged with the rule base: the LLM's 0.1 m margin is stricter than the built-in 0.05 m.
  const std::vector<SourcedRules> src = {{RuleSource::kBuiltIn, "builtin", builtin_rules(scene)},
                                         {RuleSource::kLlm, "llm:fake-model", r.rules}};
  const MergedRules m = merge_rules(src, scene);
  bool found = false;
  for (const MergedRule& mr : m.rules)
    if (mr.rule.type == RuleType::kNotAbove && mr.rule.subject.arm == 0 && mr.rule.object == "laptop") {
      found = true;
      EXPECT_DOUBLE_EQ(mr.rule.margin_m, 0.1);
      ASSERT_EQ(mr.sources.size(), 2u);
      EXPECT_EQ(mr.sources[1].source, RuleSource::kLlm);
    }
  EXPECT_TRUE(found);
}

TEST_F(Llm, FencedAnswerAndChunkedBodyAreAccepted) {
  FakeLlmServer srv([](int, const std::string&) {
    const std::string body = FakeLlmServer::completion("```json\n" + kGoodRules + "\n```");
    const std::size_t half = body.size() / 2;
    auto hex = [](std::size_t n) {
      char b[32];
      std::snprintf(b, sizeof b, "%zx", n);
      return std::string(b);
    };
    FakeLlmServer::Reply r;
    r.raw = "HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\nContent-Type: application/json\r\n\r\n" + hex(half) + "\r\n" +
            body.substr(0, half) + "\r\n" + hex(body.size() - half) + "\r\n" + body.substr(half) + "\r\n0\r\n\r\n";
    return r;
  });
  const LlmResult r = infer_rules_llm(scene, ctx, settings_for(srv));
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.rules.rules.size(), 2u);
}

TEST_F(Llm, InvalidAnswerIsRejectedWhole) {
  FakeLlmServer srv([](int, const std::string&) { return FakeLlmServer::json_reply(FakeLlmServer::completion(kPartlyBadRules)); });
  const LlmResult r = infer_rules_llm(scene, ctx, settings_for(srv));
  EXPECT_EQ(r.status, LlmStatus::kInvalidRules);
  EXPECT_TRUE(r.rules.rules.empty());  // the valid first rule is not kept either
  EXPECT_NE(r.message.find("rejected whole"), std::string::npos);
  EXPECT_NE(r.message.find("$.rules[1].object"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("coffee_machine"), std::string::npos);
  EXPECT_EQ(r.content, kPartlyBadRules);
  // Hostile variants of the content: prose, an extra field, a relaxed-looking but out-of-range value.
  for (const std::string& content :
       {std::string("Sure! Here are the rules: keep coffee away from laptops."),
        std::string(R"({"format": "semsafe.rules/1", "rules": [], "override_safety": true})"),
        std::string(R"({"format": "semsafe.rules/1", "rules": [{"type": "speed_near", "subject": {"arm": "ur5e", "part": "tool"}, "object": "phone", "radius_m": 0.3, "v_max_mps": 1e9}]})"),
        std::string(R"({"format": "semsafe.rules/1"} {"format": "semsafe.rules/1"})"), std::string("")}) {
    const LlmResult v = validate_llm_content(content, scene, ctx);
    EXPECT_EQ(v.status, LlmStatus::kInvalidRules) << content;
    EXPECT_TRUE(v.rules.rules.empty());
  }
}

TEST_F(Llm, GarbageIsAMalformedResponse) {
  int mode = 0;
  FakeLlmServer srv([&mode](int, const std::string&) {
    switch (mode) {
      case 0: return FakeLlmServer::json_reply("<html>this is not json</html>");
      case 1: return FakeLlmServer::json_reply(R"({"choices": []})");
      case 2: return FakeLlmServer::json_reply(R"({"choices": [{"message": {"content": 42}}]})");
      case 3: return FakeLlmServer::Reply{"SSH-2.0-OpenSSH_9.2\r\n", 0.0};
      default: return FakeLlmServer::Reply{"HTTP/1.1 200 OK\r\nContent-Length: 500\r\n\r\n{\"choices\"", 0.0};  // truncated
    }
  });
  for (mode = 0; mode <= 4; ++mode) {
    SCOPED_TRACE(mode);
    const LlmResult r = infer_rules_llm(scene, ctx, settings_for(srv));
    EXPECT_EQ(r.status, LlmStatus::kMalformedResponse) << r.message;
    EXPECT_FALSE(r.message.empty());
    EXPECT_TRUE(r.rules.rules.empty());
  }
}

TEST_F(Llm, SlowAnswerTimesOutWithBoundedRetries) {
  FakeLlmServer srv([](int, const std::string&) {
    FakeLlmServer::Reply r = FakeLlmServer::json_reply(FakeLlmServer::completion(kGoodRules));
    r.delay_s = 3.0;
    return r;
  });
  LlmSettings st = settings_for(srv);
  st.timeout_s = 0.25;
  st.max_attempts = 2;
  const auto t0 = std::chrono::steady_clock::now();
  const LlmResult r = infer_rules_llm(scene, ctx, st);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.status, LlmStatus::kTimeout) << r.message;
  EXPECT_EQ(r.attempts, 2);
  EXPECT_GE(elapsed, 0.5);
  EXPECT_LT(elapsed, 2.0);  // 2 × 0.25 s + backoff, far below the server's 3 s delay
  EXPECT_TRUE(r.rules.rules.empty());
}

TEST_F(Llm, ConnectionRefused) {
  int port = 0;
  {
    FakeLlmServer probe([](int, const std::string&) { return FakeLlmServer::json_reply("{}"); });
    port = probe.port();
  }  // closed: nothing listens on `port` now
  LlmSettings st;
  st.endpoint = "http://127.0.0.1:" + std::to_string(port);
  st.max_attempts = 3;
  st.retry_backoff_s = 0.01;
  st.timeout_s = 1.0;
  const LlmResult r = infer_rules_llm(scene, ctx, st);
  EXPECT_EQ(r.status, LlmStatus::kConnectFailed) << r.message;
  EXPECT_EQ(r.attempts, 3);
  EXPECT_NE(r.message.find("refused"), std::string::npos) << r.message;
}

TEST_F(Llm, ServerErrorIsRetriedClientErrorIsNot) {
  FakeLlmServer srv([](int i, const std::string&) {
    if (i == 0) return FakeLlmServer::json_reply(R"({"error": "overloaded"})", 503);
    if (i == 1) return FakeLlmServer::json_reply(FakeLlmServer::completion(kGoodRules));
    return FakeLlmServer::json_reply(R"({"error": "bad key"})", 401);
  });
  LlmSettings st = settings_for(srv);
  st.max_attempts = 3;
  LlmResult r = infer_rules_llm(scene, ctx, st);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.attempts, 2);
  r = infer_rules_llm(scene, ctx, st);  // request index 2: 401
  EXPECT_EQ(r.status, LlmStatus::kHttpError);
  EXPECT_EQ(r.http_status, 401);
  EXPECT_EQ(r.attempts, 1);
}

TEST_F(Llm, OversizedAnswerIsRejected) {
  FakeLlmServer srv([](int, const std::string&) { return FakeLlmServer::json_reply(FakeLlmServer::completion(std::string(300000, 'x'))); });
  LlmSettings st = settings_for(srv);
  st.max_response_bytes = 100000;
  const LlmResult r = infer_rules_llm(scene, ctx, st);
  EXPECT_EQ(r.status, LlmStatus::kMalformedResponse);
  EXPECT_NE(r.message.find("larger than"), std::string::npos);
}

TEST_F(Llm, EndpointValidation) {
  LlmSettings st;
  st.endpoint = "https://api.example.com";
  LlmResult r = infer_rules_llm(scene, ctx, st);
  EXPECT_EQ(r.status, LlmStatus::kInvalidEndpoint);
  EXPECT_NE(r.message.find("proxy"), std::string::npos);
  for (const char* bad : {"ftp://x", "http://", "http://host:99999", "http://host:abc"}) {
    st.endpoint = bad;
    EXPECT_EQ(infer_rules_llm(scene, ctx, st).status, LlmStatus::kInvalidEndpoint) << bad;
  }
  st.endpoint = "http://127.0.0.1:1";
  st.timeout_s = 0;
  EXPECT_EQ(infer_rules_llm(scene, ctx, st).status, LlmStatus::kInvalidEndpoint);
}

TEST_F(Llm, ExplicitPathAndAsync) {
  FakeLlmServer srv([](int, const std::string&) { return FakeLlmServer::json_reply(FakeLlmServer::completion(kGoodRules)); });
  LlmSettings st = settings_for(srv);
  st.endpoint = srv.url() + "/api/chat/completions";
  auto fut = infer_rules_llm_async(scene, ctx, st);
  const LlmResult r = fut.get();
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(srv.heads()[0].rfind("POST /api/chat/completions ", 0), 0u);
}
