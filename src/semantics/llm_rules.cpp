// LLM rule inference over an OpenAI-compatible chat-completions endpoint (llm_rules.hpp).
#include "semsafe/llm_rules.hpp"

#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "http_client.hpp"
#include "semsafe/error.hpp"

namespace semsafe::semantics {

const char* llm_status_name(LlmStatus s) noexcept {
  switch (s) {
    case LlmStatus::kOk: return "ok";
    case LlmStatus::kInvalidEndpoint: return "invalid_endpoint";
    case LlmStatus::kConnectFailed: return "connect_failed";
    case LlmStatus::kTimeout: return "timeout";
    case LlmStatus::kHttpError: return "http_error";
    case LlmStatus::kMalformedResponse: return "malformed_response";
    case LlmStatus::kInvalidRules: return "invalid_rules";
  }
  return "?";
}

namespace {
using json = nlohmann::json;

constexpr const char* kSystemPrompt =
    "You are the rule-inference component of a robot safety filter. Given a scene of a dual-arm robot cell, "
    "answer with ONE JSON document and nothing else, in the schema \"semsafe.rules/1\":\n"
    "{\"format\": \"semsafe.rules/1\", \"rules\": [RULE, ...]}\n"
    "RULE is one of\n"
    " {\"type\": \"keep_out\", \"subject\": SUBJECT, \"object\": OBJECT_ID, \"margin_m\": 0..2, \"reason\": TEXT}\n"
    " {\"type\": \"not_above\", \"subject\": SUBJECT, \"object\": OBJECT_ID, \"margin_m\": 0..2, \"reason\": TEXT}\n"
    " {\"type\": \"keep_upright\", \"subject\": {\"arm\": ARM, \"part\": \"held_object\"}, \"max_tilt_rad\": (0, 1.5708], \"reason\": TEXT}\n"
    " {\"type\": \"speed_near\", \"subject\": SUBJECT, \"object\": OBJECT_ID, \"radius_m\": (0, 5], \"v_max_mps\": 0..5, \"reason\": TEXT}\n"
    "SUBJECT is {\"arm\": ARM, \"part\": \"tool\"} or {\"arm\": ARM, \"part\": \"held_object\"} or "
    "{\"arm\": ARM, \"part\": \"links\", \"links\": [LINK, ...]}.\n"
    "Use only the arm names, link names and object ids listed in the scene. No other fields. "
    "Give the rules a careful person would follow to avoid spills, breakage, burns, cuts and injuries "
    "(e.g. never carry liquid above electronics).";

std::string fmt3(const Vec3& v) {
  std::ostringstream ss;
  ss.setf(std::ios::fixed);
  ss.precision(3);
  ss << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return ss.str();
}

std::string strip_fence(const std::string& content) {
  const auto first = content.find_first_not_of(" \t\r\n");
  if (first == std::string::npos) return content;
  const auto last = content.find_last_not_of(" \t\r\n");
  std::string s = content.substr(first, last - first + 1);
  if (s.rfind("```", 0) != 0) return s;
  const auto nl = s.find('\n');
  if (nl == std::string::npos || s.size() < nl + 4 || s.compare(s.size() - 3, 3, "```") != 0) return s;  // parse will fail
  return s.substr(nl + 1, s.size() - 3 - nl - 1);
}
}  // namespace

std::string scene_summary(const Scene& scene, const RuleContext& ctx) {
  std::ostringstream ss;
  ss << "Scene \"" << scene.name << "\" (world frame: metres, z up, table at z = 0).\nArms:\n";
  for (const auto& a : ctx.arms) {
    ss << "- " << a.name << " (links:";
    for (const auto& l : a.links) ss << " " << l;
    const int ai = scene.arm_index(a.name);
    const int h = ai >= 0 ? scene.held_by(ai) : -1;
    ss << ")" << (h >= 0 ? " holds \"" + scene.objects[static_cast<std::size_t>(h)].id + "\"" : " holds nothing") << "\n";
  }
  ss << "Objects:\n";
  for (std::size_t i = 0; i < scene.objects.size(); ++i) {
    const SceneObject& o = scene.objects[i];
    const geometry::ConvexPolytope w = o.shape.transformed(o.pose.linear(), o.pose.translation());
    Vec3 lo = Vec3::Constant(1e300), hi = Vec3::Constant(-1e300);
    for (int v = 0; v < w.num_vertices(); ++v) {
      lo = lo.cwiseMin(w.vertex(v));
      hi = hi.cwiseMax(w.vertex(v));
    }
    ss << "- id \"" << o.id << "\", label \"" << o.label << "\", attributes [" << to_string(o.attributes) << "], centre "
       << fmt3(0.5 * (lo + hi)) << ", size " << fmt3(hi - lo);
    const int holder = scene.holder_of(static_cast<int>(i));
    if (holder >= 0) ss << ", held by " << scene.arms[static_cast<std::size_t>(holder)];
    ss << "\n";
  }
  return ss.str();
}

std::string build_chat_request(const Scene& scene, const RuleContext& ctx, const LlmSettings& st) {
  json body;
  body["model"] = st.model;
  body["temperature"] = st.temperature;
  body["stream"] = false;
  body["messages"] = json::array({json{{"role", "system"}, {"content", kSystemPrompt}},
                                  json{{"role", "user"}, {"content", scene_summary(scene, ctx) + "\nAnswer with the rules JSON only."}}});
  return body.dump();
}

LlmResult validate_llm_content(const std::string& content, const Scene& scene, const RuleContext& ctx, const std::string& origin) {
  LlmResult r;
  r.content = content;
  try {
    r.rules = parse_rules(strip_fence(content), ctx, &scene, origin);
    // Object ids were checked against the scene; resolve the rest (subjects vs grasps are judged by
    // merge_rules, which keeps such rules inactive rather than invalid).
    r.status = LlmStatus::kOk;
  } catch (const Error& e) {
    r.status = LlmStatus::kInvalidRules;
    r.message = std::string("LLM answer rejected whole: ") + e.what();
    r.rules = RuleSet{};
  }
  return r;
}

LlmResult infer_rules_llm(const Scene& scene, const RuleContext& ctx, const LlmSettings& st) {
  LlmResult result;
  detail::HttpUrl url;
  std::string msg;
  if (!detail::parse_http_url(st.endpoint, url, msg)) {
    result.status = LlmStatus::kInvalidEndpoint;
    result.message = msg;
    return result;
  }
  const std::string suffix = "/chat/completions";
  if (url.path.size() < suffix.size() || url.path.compare(url.path.size() - suffix.size(), suffix.size(), suffix) != 0) {
    if (!url.path.empty() && url.path.back() == '/') url.path.pop_back();
    url.path += "/v1/chat/completions";
  }
  if (!(st.timeout_s > 0.0) || !std::isfinite(st.timeout_s)) {
    result.status = LlmStatus::kInvalidEndpoint;
    result.message = "timeout_s must be finite and > 0";
    return result;
  }
  const std::string body = build_chat_request(scene, ctx, st);
  const std::string headers = st.api_key.empty() ? std::string() : "Authorization: Bearer " + st.api_key + "\r\n";
  const int attempts = std::max(1, st.max_attempts);
  for (int a = 1; a <= attempts; ++a) {
    result.attempts = a;
    const detail::HttpResponse res = detail::http_post(url, body, "application/json", headers, st.timeout_s, st.max_response_bytes);
    result.http_status = res.status;
    bool retry = false;
    switch (res.error) {
      case detail::HttpError::kNone: break;
      case detail::HttpError::kBadUrl: result.status = LlmStatus::kInvalidEndpoint; break;
      case detail::HttpError::kConnect: result.status = LlmStatus::kConnectFailed; retry = true; break;
      case detail::HttpError::kTimeout: result.status = LlmStatus::kTimeout; retry = true; break;
      case detail::HttpError::kMalformed:
      case detail::HttpError::kTooLarge: result.status = LlmStatus::kMalformedResponse; break;
    }
    if (res.error != detail::HttpError::kNone) {
      result.message = res.message;
    } else if (res.status != 200) {
      result.status = LlmStatus::kHttpError;
      result.message = "HTTP status " + std::to_string(res.status) + ": " + res.body.substr(0, 200);
      retry = res.status >= 500 || res.status == 429;
    } else {
      json j;
      try {
        j = json::parse(res.body);
      } catch (const json::parse_error& e) {
        result.status = LlmStatus::kMalformedResponse;
        result.message = std::string("answer is not JSON: ") + e.what();
        return result;
      }
      const json* content = nullptr;
      if (j.is_object() && j.contains("choices") && j["choices"].is_array() && !j["choices"].empty() && j["choices"][0].is_object() &&
          j["choices"][0].contains("message") && j["choices"][0]["message"].is_object() &&
          j["choices"][0]["message"].contains("content") && j["choices"][0]["message"]["content"].is_string())
        content = &j["choices"][0]["message"]["content"];
      if (!content) {
        result.status = LlmStatus::kMalformedResponse;
        result.message = "answer has no string choices[0].message.content";
        return result;
      }
      LlmResult v = validate_llm_content(content->get<std::string>(), scene, ctx, "llm:" + st.model);
      v.attempts = result.attempts;
      v.http_status = result.http_status;
      return v;
    }
    if (!retry || a == attempts) return result;
    std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, st.retry_backoff_s)));
  }
  return result;
}

std::future<LlmResult> infer_rules_llm_async(Scene scene, RuleContext context, LlmSettings settings) {
  return std::async(std::launch::async, [s = std::move(scene), c = std::move(context), st = std::move(settings)]() {
    return infer_rules_llm(s, c, st);
  });
}

}  // namespace semsafe::semantics
