#include "io/json_ctx.hpp"

#include <fstream>
#include <set>
#include <sstream>

namespace semsafe::detail {

json parse_text(std::string_view text, const std::string& origin) {
  struct Frame {
    bool object;
    std::size_t index = 0;  // arrays: elements begun so far
    std::string key;        // objects: the current key
    std::set<std::string> keys;
  };
  std::vector<Frame> stack;
  auto path = [&] {
    std::string p = "$";
    for (const Frame& f : stack) p += f.object ? "." + f.key : "[" + std::to_string(f.index - 1) + "]";
    return p;
  };
  auto begin_value = [&] {
    if (!stack.empty() && !stack.back().object) ++stack.back().index;
  };
  const json::parser_callback_t guard = [&](int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        begin_value();
        if (stack.size() >= kMaxJsonDepth)
          throw Error(ErrorCode::kParse, origin + ": " + path() + ": nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
        stack.push_back(Frame{event == json::parse_event_t::object_start, 0, {}, {}});
        break;
      case json::parse_event_t::key: {
        Frame& f = stack.back();
        f.key = parsed.get<std::string>();
        if (!f.keys.insert(f.key).second) throw Error(ErrorCode::kParse, origin + ": " + path() + ": duplicate key (each key once per object)");
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end: stack.pop_back(); break;
      case json::parse_event_t::value: begin_value(); break;
    }
    return true;
  };
  try {
    return json::parse(text.begin(), text.end(), guard);
  } catch (const json::parse_error& e) {
    throw Error(ErrorCode::kParse, origin + ": $: not valid JSON (" + std::string(e.what()) + ")");
  } catch (const json::out_of_range& e) {
    // nlohmann reports a literal that overflows a double (1e999) here, before any path exists.
    throw Error(ErrorCode::kNotFinite, origin + ": $: a number is not finite (" + std::string(e.what()) + ")");
  } catch (const json::exception& e) {
    throw Error(ErrorCode::kParse, origin + ": $: not valid JSON (" + std::string(e.what()) + ")");
  }
}

std::string read_text_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error(ErrorCode::kIo, path + ": cannot open file");
  std::ostringstream ss;
  ss << f.rdbuf();
  if (f.bad()) throw Error(ErrorCode::kIo, path + ": read error");
  return ss.str();
}

}  // namespace semsafe::detail
