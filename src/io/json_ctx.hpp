#pragma once
// Private helpers shared by every strict JSON reader (models, tools, cells, scenes, rules): each
// error names the origin (file name or "<string>") and the JSON path of the offending value, e.g.
// "cell.json: $.robots[1].base.rpy[2]: expected a number". Not installed.
#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "semsafe/error.hpp"

namespace semsafe::detail {

using json = nlohmann::json;
using JsonVec3 = Eigen::Vector3d;
using JsonIso3 = Eigen::Isometry3d;

inline std::string idx(const std::string& path, std::size_t i) { return path + "[" + std::to_string(i) + "]"; }

struct JsonCtx {
  std::string origin;

  [[noreturn]] void fail(const std::string& path, const std::string& what, ErrorCode code = ErrorCode::kParse) const {
    throw Error(code, origin + ": " + path + ": " + what);
  }
  void only(const json& j, const std::string& path, std::initializer_list<const char*> allowed) const {
    if (!j.is_object()) fail(path, "expected an object");
    for (auto it = j.begin(); it != j.end(); ++it) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || it.key() == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(path + "." + it.key(), "unknown field (allowed: " + list + ")");
      }
    }
  }
  const json& req(const json& j, const std::string& path, const char* key) const {
    if (!j.contains(key)) fail(path + "." + key, "required field is missing");
    return j.at(key);
  }
  double num(const json& j, const std::string& path) const {
    if (!j.is_number()) fail(path, "expected a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(path, "number is not finite", ErrorCode::kNotFinite);
    return v;
  }
  double num_in(const json& j, const std::string& path, double lo, double hi, bool lo_open = false) const {
    const double v = num(j, path);
    if (v < lo || v > hi || (lo_open && v == lo))
      fail(path, "value " + std::to_string(v) + " outside " + (lo_open ? "(" : "[") + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
    return v;
  }
  std::string str(const json& j, const std::string& path) const {
    if (!j.is_string()) fail(path, "expected a string");
    return j.get<std::string>();
  }
  const json& arr(const json& j, const std::string& path) const {
    if (!j.is_array()) fail(path, "expected an array");
    return j;
  }
  JsonVec3 vec3(const json& j, const std::string& path) const {
    if (!j.is_array() || j.size() != 3) fail(path, "expected an array of 3 numbers");
    return JsonVec3(num(j[0], path + "[0]"), num(j[1], path + "[1]"), num(j[2], path + "[2]"));
  }
  // {"xyz": [..], "rpy": [..]} or {"xyz": [..], "quat_wxyz": [..]} (URDF rpy: R = Rz(y) Ry(p) Rx(r)).
  JsonIso3 pose(const json& j, const std::string& path) const {
    only(j, path, {"xyz", "rpy", "quat_wxyz"});
    JsonIso3 t = JsonIso3::Identity();
    if (j.contains("xyz")) t.translation() = vec3(j["xyz"], path + ".xyz");
    if (j.contains("rpy") && j.contains("quat_wxyz")) fail(path, "give either rpy or quat_wxyz, not both");
    if (j.contains("rpy")) {
      const JsonVec3 rpy = vec3(j["rpy"], path + ".rpy");
      t.linear() = (Eigen::AngleAxisd(rpy[2], JsonVec3::UnitZ()) * Eigen::AngleAxisd(rpy[1], JsonVec3::UnitY()) *
                    Eigen::AngleAxisd(rpy[0], JsonVec3::UnitX()))
                       .toRotationMatrix();
    }
    if (j.contains("quat_wxyz")) {
      const std::string p = path + ".quat_wxyz";
      const json& q = j["quat_wxyz"];
      if (!q.is_array() || q.size() != 4) fail(p, "expected an array of 4 numbers [w, x, y, z]");
      Eigen::Quaterniond quat(num(q[0], p + "[0]"), num(q[1], p + "[1]"), num(q[2], p + "[2]"), num(q[3], p + "[3]"));
      if (std::abs(quat.norm() - 1.0) > 1e-6) fail(p, "quaternion is not unit length (norm " + std::to_string(quat.norm()) + ")");
      t.linear() = quat.normalized().toRotationMatrix();
    }
    return t;
  }
  void format(const json& j, const std::string& expected) const {
    if (!j.is_object()) fail("$", "expected a JSON object");
    const std::string f = str(req(j, "$", "format"), "$.format");
    if (f != expected) fail("$.format", "expected \"" + expected + "\", got \"" + f + "\"");
  }
  // Optional "notes": an array of strings (free text for people), returned.
  std::vector<std::string> notes(const json& j, const std::string& path = "$") const {
    std::vector<std::string> out;
    if (!j.contains("notes")) return out;
    const json& n = arr(j["notes"], path + ".notes");
    for (std::size_t i = 0; i < n.size(); ++i) out.push_back(str(n[i], idx(path + ".notes", i)));
    return out;
  }
};

// Deepest nesting of objects and arrays a document may have (ours need 6).
inline constexpr std::size_t kMaxJsonDepth = 64;

// Parses text into JSON; syntax errors become kParse with the byte position. Strict where the
// reader is lenient: a key repeated in one object (which would keep the last value silently: a
// reviewer reads one margin, the filter enforces another) and nesting deeper than kMaxJsonDepth
// are kParse errors naming the path.
json parse_text(std::string_view text, const std::string& origin);

// Reads a whole file; kIo (naming the path) on failure.
std::string read_text_file(const std::string& path);

}  // namespace semsafe::detail
