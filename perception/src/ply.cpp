// Point clouds: PLY (ascii, binary_little_endian) and PCD (ascii, binary) readers and writers,
// and the projection of a camera-frame cloud into the camera's depth / colour images (the
// pipeline's input).
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"

namespace semsafe::perception {
namespace {

[[noreturn]] void fail(ErrorCode c, const std::string& msg) { throw Error(c, msg); }

enum class PType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

bool ptype_from(const std::string& s, PType& t) {
  static const std::pair<const char*, PType> names[] = {
      {"char", PType::kI8},    {"int8", PType::kI8},     {"uchar", PType::kU8},   {"uint8", PType::kU8},    {"short", PType::kI16},
      {"int16", PType::kI16},  {"ushort", PType::kU16},  {"uint16", PType::kU16}, {"int", PType::kI32},     {"int32", PType::kI32},
      {"uint", PType::kU32},   {"uint32", PType::kU32},  {"float", PType::kF32},  {"float32", PType::kF32}, {"double", PType::kF64},
      {"float64", PType::kF64}};
  for (const auto& [n, v] : names)
    if (s == n) {
      t = v;
      return true;
    }
  return false;
}

std::size_t ptype_size(PType t) {
  switch (t) {
    case PType::kI8:
    case PType::kU8: return 1;
    case PType::kI16:
    case PType::kU16: return 2;
    case PType::kI32:
    case PType::kU32:
    case PType::kF32: return 4;
    case PType::kF64: return 8;
  }
  return 0;
}

struct Property {
  std::string name;
  PType type = PType::kF32;
  bool list = false;
};
struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<Property> props;
};

template <class T>
double load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return static_cast<double>(v);
}

double read_le(const unsigned char* p, PType t) {
  static_assert(std::endian::native == std::endian::little, "PLY binary reader assumes a little-endian host");
  switch (t) {
    case PType::kI8: return load<std::int8_t>(p);
    case PType::kU8: return load<std::uint8_t>(p);
    case PType::kI16: return load<std::int16_t>(p);
    case PType::kU16: return load<std::uint16_t>(p);
    case PType::kI32: return load<std::int32_t>(p);
    case PType::kU32: return load<std::uint32_t>(p);
    case PType::kF32: return load<float>(p);
    case PType::kF64: return load<double>(p);
  }
  return 0;
}

constexpr std::size_t kMaxPoints = 50'000'000;

// The normalised undistorted coordinates of pixel (u, v): plumb_bob inverted by fixed-point
// iteration (the same as the pipeline's ray table).
void undistort(const CameraInfo& c, int u, int v, double& x, double& y) {
  const auto& D = c.D;
  const double xd = (u - c.cx) / c.fx, yd = (v - c.cy) / c.fy;
  x = xd;
  y = yd;
  for (int it = 0; it < 20; ++it) {
    const double r2 = x * x + y * y, rad = 1 + D[0] * r2 + D[1] * r2 * r2 + D[4] * r2 * r2 * r2;
    const double dx = 2 * D[2] * x * y + D[3] * (r2 + 2 * x * x), dy = D[2] * (r2 + 2 * y * y) + 2 * D[3] * x * y;
    x = (xd - dx) / rad;
    y = (yd - dy) / rad;
  }
}

}  // namespace

PointCloud parse_ply(std::string_view data, const std::string& origin) {
  const std::string& o = origin;
  // ---- header ----
  if (data.substr(0, 3) != "ply" || data.size() < 4 || (data[3] != '\n' && data[3] != '\r'))
    fail(ErrorCode::kParse, o + ": not a PLY file (no \"ply\" magic line)");
  const std::size_t end = data.find("end_header");
  if (end == std::string_view::npos) fail(ErrorCode::kParse, o + ": PLY header has no end_header line");
  std::size_t body = data.find('\n', end);
  if (body == std::string_view::npos) fail(ErrorCode::kParse, o + ": nothing after end_header (truncated)");
  ++body;
  std::istringstream hs{std::string(data.substr(0, end))};
  std::string line;
  std::getline(hs, line);  // "ply"
  int format = -1;         // 0 ascii, 1 binary_little_endian
  std::vector<Element> elems;
  int ln = 1;
  while (std::getline(hs, line)) {
    ++ln;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    const std::string where = o + ": header line " + std::to_string(ln);
    if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
    if (kw == "format") {
      std::string f, ver;
      ls >> f >> ver;
      if (f == "ascii") format = 0;
      else if (f == "binary_little_endian") format = 1;
      else if (f == "binary_big_endian") fail(ErrorCode::kParse, where + ": binary_big_endian PLY is not supported (ascii and binary_little_endian are)");
      else fail(ErrorCode::kParse, where + ": unknown format \"" + f + "\"");
      if (ver != "1.0") fail(ErrorCode::kParse, where + ": PLY version \"" + ver + "\" (expected 1.0)");
    } else if (kw == "element") {
      Element e;
      std::string count;
      ls >> e.name >> count;
      char* endp = nullptr;
      const double c = std::strtod(count.c_str(), &endp);
      if (e.name.empty() || count.empty() || *endp != '\0' || !(c >= 0) || c != std::floor(c))
        fail(ErrorCode::kParse, where + ": element needs a name and a non-negative integer count");
      if (c > static_cast<double>(kMaxPoints)) fail(ErrorCode::kCapacity, where + ": element " + e.name + " count " + count + " exceeds 5e7");
      e.count = static_cast<std::size_t>(c);
      elems.push_back(std::move(e));
    } else if (kw == "property") {
      if (elems.empty()) fail(ErrorCode::kParse, where + ": property before any element");
      Property p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        PType a, b;
        if (!ptype_from(ct, a) || !ptype_from(it, b)) fail(ErrorCode::kParse, where + ": unknown list property types");
        p.list = true;
        p.type = b;
      } else {
        ls >> p.name;
        if (!ptype_from(t, p.type)) fail(ErrorCode::kParse, where + ": unknown property type \"" + t + "\"");
      }
      if (p.name.empty()) fail(ErrorCode::kParse, where + ": property without a name");
      elems.back().props.push_back(p);
    } else {
      fail(ErrorCode::kParse, where + ": unknown header keyword \"" + kw + "\"");
    }
  }
  if (format < 0) fail(ErrorCode::kParse, o + ": PLY header has no format line");
  std::size_t vi = elems.size();
  for (std::size_t i = 0; i < elems.size(); ++i)
    if (elems[i].name == "vertex") vi = i;
  if (vi == elems.size()) fail(ErrorCode::kParse, o + ": PLY header declares no vertex element");
  const Element& V = elems[vi];
  int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1;
  for (std::size_t k = 0; k < V.props.size(); ++k) {
    const Property& p = V.props[k];
    if (p.list) fail(ErrorCode::kParse, o + ": vertex property " + p.name + " is a list (not supported)");
    const int kk = static_cast<int>(k);
    if (p.name == "x") ix = kk;
    else if (p.name == "y") iy = kk;
    else if (p.name == "z") iz = kk;
    else if (p.name == "red" || p.name == "diffuse_red") ir = kk;
    else if (p.name == "green" || p.name == "diffuse_green") ig = kk;
    else if (p.name == "blue" || p.name == "diffuse_blue") ib = kk;
  }
  if (ix < 0 || iy < 0 || iz < 0) fail(ErrorCode::kParse, o + ": vertex element lacks one of the properties x, y, z");
  for (int k : {ix, iy, iz}) {
    const PType t = V.props[static_cast<std::size_t>(k)].type;
    if (t != PType::kF32 && t != PType::kF64)
      fail(ErrorCode::kParse, o + ": vertex property " + V.props[static_cast<std::size_t>(k)].name + " must be float or double");
  }
  const bool colour = ir >= 0 && ig >= 0 && ib >= 0;
  if ((ir >= 0 || ig >= 0 || ib >= 0) && !colour) fail(ErrorCode::kParse, o + ": vertex colour needs all of red, green, blue");
  if (colour)
    for (int k : {ir, ig, ib})
      if (V.props[static_cast<std::size_t>(k)].type != PType::kU8)
        fail(ErrorCode::kParse, o + ": vertex colour property " + V.props[static_cast<std::size_t>(k)].name + " must be uchar");

  // Storage grows with the data actually present (ascii) or is sized after the byte count was
  // checked (binary): a header declaring 5e7 points over a short file allocates nothing big.
  PointCloud cloud;
  std::vector<double> vals(V.props.size());
  auto store = [&](std::size_t) {
    // beyond the float range (a damaged double, "1e400") = no measurement, not a cast overflow
    auto f32 = [](double x) {
      return std::abs(x) <= static_cast<double>(std::numeric_limits<float>::max()) ? static_cast<float>(x) : std::numeric_limits<float>::quiet_NaN();
    };
    cloud.xyz.push_back({f32(vals[static_cast<std::size_t>(ix)]), f32(vals[static_cast<std::size_t>(iy)]), f32(vals[static_cast<std::size_t>(iz)])});
    if (colour) {
      // uchar values: ascii text may say 300 or -1; clamp rather than wrap
      auto u8 = [](double x) { return static_cast<std::uint8_t>(std::isfinite(x) ? std::clamp(x, 0.0, 255.0) : 0.0); };
      cloud.rgb.push_back({u8(vals[static_cast<std::size_t>(ir)]), u8(vals[static_cast<std::size_t>(ig)]), u8(vals[static_cast<std::size_t>(ib)])});
    }
  };
  const bool vertex_last = vi + 1 == elems.size();
  if (format == 0) {
    // ---- ascii body: one line per item ----
    std::size_t pos = body;
    int line_no = ln + 1;
    auto next_line = [&](std::string_view& out) {
      while (pos < data.size()) {
        std::size_t e = data.find('\n', pos);
        if (e == std::string_view::npos) e = data.size();
        out = data.substr(pos, e - pos);
        pos = e + 1;
        ++line_no;
        if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
        if (out.find_first_not_of(" \t") != std::string_view::npos) return true;
      }
      return false;
    };
    std::string_view l;
    for (std::size_t e = 0; e < vi; ++e)
      for (std::size_t i = 0; i < elems[e].count; ++i)
        if (!next_line(l)) fail(ErrorCode::kParse, o + ": truncated in element " + elems[e].name);
    for (std::size_t i = 0; i < V.count; ++i) {
      if (!next_line(l))
        fail(ErrorCode::kParse, o + ": truncated: the header declares " + std::to_string(V.count) + " vertices, the file has " + std::to_string(i));
      std::string s(l);
      const char* c = s.c_str();
      for (std::size_t k = 0; k < vals.size(); ++k) {
        char* endp = nullptr;
        vals[k] = std::strtod(c, &endp);
        if (endp == c)
          fail(ErrorCode::kParse, o + ": line " + std::to_string(line_no) + ": expected " + std::to_string(vals.size()) + " numbers per vertex, got " +
                                      std::to_string(k));
        c = endp;
      }
      while (*c == ' ' || *c == '\t') ++c;
      if (*c != '\0')
        fail(ErrorCode::kParse, o + ": line " + std::to_string(line_no) + ": more than " + std::to_string(vals.size()) + " values per vertex");
      store(i);
    }
    if (vertex_last && next_line(l))
      fail(ErrorCode::kParse, o + ": line " + std::to_string(line_no) + ": data after the " + std::to_string(V.count) +
                                  " declared vertices (wrong vertex count in the header?)");
  } else {
    // ---- binary little-endian body ----
    std::size_t pos = body;
    for (std::size_t e = 0; e < vi; ++e) {
      std::size_t stride = 0;
      for (const Property& p : elems[e].props) {
        if (p.list) fail(ErrorCode::kParse, o + ": list property in element " + elems[e].name + " before the vertices (not supported in binary)");
        stride += ptype_size(p.type);
      }
      pos += stride * elems[e].count;
    }
    std::size_t stride = 0;
    std::vector<std::size_t> off(V.props.size());
    for (std::size_t k = 0; k < V.props.size(); ++k) {
      off[k] = stride;
      stride += ptype_size(V.props[k].type);
    }
    const std::size_t need = stride * V.count;
    const std::size_t have = pos <= data.size() ? data.size() - pos : 0;
    if (have < need)
      fail(ErrorCode::kParse, o + ": truncated: the header declares " + std::to_string(V.count) + " vertices (" + std::to_string(need) +
                                  " bytes), " + std::to_string(have) + " bytes follow");
    if (vertex_last && have > need)
      fail(ErrorCode::kParse, o + ": " + std::to_string(have - need) + " bytes after the " + std::to_string(V.count) +
                                  " declared vertices (wrong vertex count in the header?)");
    cloud.xyz.reserve(V.count);
    if (colour) cloud.rgb.reserve(V.count);
    const auto* p = reinterpret_cast<const unsigned char*>(data.data()) + pos;
    for (std::size_t i = 0; i < V.count; ++i, p += stride) {
      for (std::size_t k = 0; k < vals.size(); ++k) vals[k] = read_le(p + off[k], V.props[k].type);
      store(i);
    }
  }
  return cloud;
}

PointCloud read_ply(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(ErrorCode::kIo, path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string s = ss.str();
  return parse_ply(s, path);
}

void write_ply(const std::string& path, const PointCloud& cloud, PlyFormat format, bool as_double) {
  if (!cloud.rgb.empty() && cloud.rgb.size() != cloud.xyz.size())
    fail(ErrorCode::kSizeMismatch, "write_ply: " + std::to_string(cloud.rgb.size()) + " colours for " + std::to_string(cloud.xyz.size()) + " points");
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) fail(ErrorCode::kIo, path + ": cannot open for writing");
  const char* t = as_double ? "double" : "float";
  f << "ply\nformat " << (format == PlyFormat::kAscii ? "ascii" : "binary_little_endian") << " 1.0\ncomment semsafe-perceive: camera optical frame, metres\n"
    << "element vertex " << cloud.xyz.size() << "\nproperty " << t << " x\nproperty " << t << " y\nproperty " << t << " z\n";
  if (!cloud.rgb.empty()) f << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  f << "end_header\n";
  const bool col = !cloud.rgb.empty();
  if (format == PlyFormat::kAscii) {
    char buf[160];
    for (std::size_t i = 0; i < cloud.xyz.size(); ++i) {
      const auto& p = cloud.xyz[i];
      // %.9g round-trips a float exactly
      int n = std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g", static_cast<double>(p[0]), static_cast<double>(p[1]), static_cast<double>(p[2]));
      if (col) n += std::snprintf(buf + n, sizeof buf - static_cast<std::size_t>(n), " %u %u %u", cloud.rgb[i][0], cloud.rgb[i][1], cloud.rgb[i][2]);
      f.write(buf, n);
      f.put('\n');
    }
  } else {
    for (std::size_t i = 0; i < cloud.xyz.size(); ++i) {
      for (float v : cloud.xyz[i]) {
        if (as_double) {
          const double d = v;
          f.write(reinterpret_cast<const char*>(&d), 8);
        } else {
          f.write(reinterpret_cast<const char*>(&v), 4);
        }
      }
      if (col) f.write(reinterpret_cast<const char*>(cloud.rgb[i].data()), 3);
    }
  }
  if (!f) fail(ErrorCode::kIo, path + ": write failed");
}

// ---------------------------------------------------------------------------------------------
// PCD (the Point Cloud Library's format, v0.7): ascii and binary, fields x y z [rgb|rgba]
// ---------------------------------------------------------------------------------------------

PointCloud parse_pcd(std::string_view data, const std::string& origin) {
  const std::string& o = origin;
  std::vector<std::string> fields;
  std::vector<int> size, count;
  std::vector<char> type;
  long long width = -1, height = -1, points = -1;
  int mode = -1;  // 0 ascii, 1 binary
  bool have_size = false, have_type = false;
  std::size_t pos = 0;
  int ln = 0;
  auto numbers = [&](std::istringstream& ls, std::vector<int>& out, const std::string& where) {
    std::string t;
    while (ls >> t) {
      char* e = nullptr;
      const long v = std::strtol(t.c_str(), &e, 10);
      if (*e != '\0' || v <= 0 || v > 8) fail(ErrorCode::kParse, where + ": \"" + t + "\" is not a size/count in 1..8");
      out.push_back(static_cast<int>(v));
    }
  };
  auto integer = [&](const std::string& t, const std::string& where) {
    char* e = nullptr;
    const long long v = std::strtoll(t.c_str(), &e, 10);
    if (t.empty() || *e != '\0' || v < 0) fail(ErrorCode::kParse, where + ": expected a non-negative integer, got \"" + t + "\"");
    if (v > static_cast<long long>(kMaxPoints)) fail(ErrorCode::kCapacity, where + ": " + t + " exceeds 5e7 points");
    return v;
  };
  while (mode < 0) {
    if (pos >= data.size()) fail(ErrorCode::kParse, o + ": PCD header has no DATA line");
    std::size_t e = data.find('\n', pos);
    if (e == std::string_view::npos) e = data.size();
    std::string line(data.substr(pos, e - pos));
    pos = e + 1;
    ++ln;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    const std::string where = o + ": header line " + std::to_string(ln);
    if (kw.empty() || kw[0] == '#') continue;
    if (kw == "VERSION") continue;
    if (kw == "FIELDS") {
      std::string f;
      while (ls >> f) fields.push_back(f);
    } else if (kw == "SIZE") {
      numbers(ls, size, where);
      have_size = true;
    } else if (kw == "COUNT") {
      numbers(ls, count, where);
    } else if (kw == "TYPE") {
      std::string t;
      while (ls >> t) {
        if (t.size() != 1 || (t[0] != 'F' && t[0] != 'U' && t[0] != 'I')) fail(ErrorCode::kParse, where + ": TYPE \"" + t + "\" (expected F, U or I)");
        type.push_back(t[0]);
      }
      have_type = true;
    } else if (kw == "WIDTH") {
      std::string t;
      ls >> t;
      width = integer(t, where);
    } else if (kw == "HEIGHT") {
      std::string t;
      ls >> t;
      height = integer(t, where);
    } else if (kw == "POINTS") {
      std::string t;
      ls >> t;
      points = integer(t, where);
    } else if (kw == "VIEWPOINT") {
      double v[7] = {0, 0, 0, 1, 0, 0, 0};
      for (double& x : v)
        if (!(ls >> x)) fail(ErrorCode::kParse, where + ": VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz)");
      const double id[7] = {0, 0, 0, 1, 0, 0, 0};
      for (int i = 0; i < 7; ++i)
        if (std::abs(v[i] - id[i]) > 1e-12)
          fail(ErrorCode::kParse, where + ": VIEWPOINT is not the identity: the points must be in the camera frame (the calibration places them)");
    } else if (kw == "DATA") {
      std::string m;
      ls >> m;
      if (m == "ascii") mode = 0;
      else if (m == "binary") mode = 1;
      else if (m == "binary_compressed") fail(ErrorCode::kParse, where + ": DATA binary_compressed is not supported (ascii and binary are)");
      else fail(ErrorCode::kParse, where + ": unknown DATA \"" + m + "\"");
    } else {
      fail(ErrorCode::kParse, where + ": unknown header keyword \"" + kw + "\"");
    }
  }
  if (fields.empty()) fail(ErrorCode::kParse, o + ": PCD header has no FIELDS");
  if (!have_size || !have_type) fail(ErrorCode::kParse, o + ": PCD header needs SIZE and TYPE");
  if (count.empty()) count.assign(fields.size(), 1);
  if (size.size() != fields.size() || type.size() != fields.size() || count.size() != fields.size())
    fail(ErrorCode::kParse, o + ": PCD header: FIELDS, SIZE, TYPE and COUNT have different lengths (" + std::to_string(fields.size()) + ", " +
                                std::to_string(size.size()) + ", " + std::to_string(type.size()) + ", " + std::to_string(count.size()) + ")");
  if (width < 0 || height < 0 || points < 0) fail(ErrorCode::kParse, o + ": PCD header needs WIDTH, HEIGHT and POINTS");
  if (width * height != points)
    fail(ErrorCode::kParse, o + ": PCD header: WIDTH × HEIGHT = " + std::to_string(width * height) + " but POINTS = " + std::to_string(points));
  int ix = -1, iy = -1, iz = -1, ic = -1;
  for (std::size_t k = 0; k < fields.size(); ++k) {
    const int kk = static_cast<int>(k);
    if (fields[k] == "x") ix = kk;
    else if (fields[k] == "y") iy = kk;
    else if (fields[k] == "z") iz = kk;
    else if (fields[k] == "rgb" || fields[k] == "rgba") ic = kk;
    if (type[k] == 'F' && size[k] != 4 && size[k] != 8) fail(ErrorCode::kParse, o + ": field " + fields[k] + ": float SIZE must be 4 or 8");
    if (type[k] != 'F' && size[k] != 1 && size[k] != 2 && size[k] != 4 && size[k] != 8)
      fail(ErrorCode::kParse, o + ": field " + fields[k] + ": integer SIZE must be 1, 2, 4 or 8");
  }
  if (ix < 0 || iy < 0 || iz < 0) fail(ErrorCode::kParse, o + ": PCD FIELDS lack one of x, y, z");
  for (int k : {ix, iy, iz})
    if (type[static_cast<std::size_t>(k)] != 'F' || count[static_cast<std::size_t>(k)] != 1)
      fail(ErrorCode::kParse, o + ": field " + fields[static_cast<std::size_t>(k)] + " must be a single float or double (TYPE F, COUNT 1)");
  if (ic >= 0 && (size[static_cast<std::size_t>(ic)] != 4 || count[static_cast<std::size_t>(ic)] != 1 || type[static_cast<std::size_t>(ic)] == 'I'))
    fail(ErrorCode::kParse, o + ": field " + fields[static_cast<std::size_t>(ic)] + " must be one packed 4-byte value (TYPE F or U, SIZE 4, COUNT 1)");
  const auto n = static_cast<std::size_t>(points);
  // value k of one point → double (ascii: text; binary: little-endian bytes)
  std::vector<std::size_t> off(fields.size());
  std::size_t stride = 0, nvals = 0;
  for (std::size_t k = 0; k < fields.size(); ++k) {
    off[k] = stride;
    stride += static_cast<std::size_t>(size[k] * count[k]);
    nvals += static_cast<std::size_t>(count[k]);
  }
  PointCloud cloud;
  auto f32 = [](double x) {
    return std::abs(x) <= static_cast<double>(std::numeric_limits<float>::max()) ? static_cast<float>(x) : std::numeric_limits<float>::quiet_NaN();
  };
  auto unpack = [](std::uint32_t c) -> std::array<std::uint8_t, 3> {
    return {static_cast<std::uint8_t>(c >> 16), static_cast<std::uint8_t>(c >> 8), static_cast<std::uint8_t>(c)};
  };
  if (mode == 1) {
    const std::size_t have = pos <= data.size() ? data.size() - pos : 0;
    if (have < n * stride)
      fail(ErrorCode::kParse, o + ": truncated: the header declares " + std::to_string(n) + " points (" + std::to_string(n * stride) + " bytes), " +
                                  std::to_string(have) + " bytes follow");
    if (have > n * stride)
      fail(ErrorCode::kParse, o + ": " + std::to_string(have - n * stride) + " bytes after the " + std::to_string(n) +
                                  " declared points (wrong POINTS in the header?)");
    cloud.xyz.reserve(n);
    if (ic >= 0) cloud.rgb.reserve(n);
    const auto* p = reinterpret_cast<const unsigned char*>(data.data()) + pos;
    auto fval = [&](int k) {
      const auto kk = static_cast<std::size_t>(k);
      return read_le(p + off[kk], size[kk] == 8 ? PType::kF64 : PType::kF32);
    };
    for (std::size_t i = 0; i < n; ++i, p += stride) {
      cloud.xyz.push_back({f32(fval(ix)), f32(fval(iy)), f32(fval(iz))});
      if (ic >= 0) {
        std::uint32_t c;
        std::memcpy(&c, p + off[static_cast<std::size_t>(ic)], 4);
        cloud.rgb.push_back(unpack(c));
      }
    }
  } else {
    std::vector<double> vals(nvals);
    std::vector<std::size_t> first(fields.size());
    for (std::size_t k = 0, v = 0; k < fields.size(); v += static_cast<std::size_t>(count[k]), ++k) first[k] = v;
    std::size_t i = 0;
    while (pos < data.size()) {
      std::size_t e = data.find('\n', pos);
      if (e == std::string_view::npos) e = data.size();
      std::string line(data.substr(pos, e - pos));
      pos = e + 1;
      ++ln;
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      if (i == n) fail(ErrorCode::kParse, o + ": line " + std::to_string(ln) + ": data after the " + std::to_string(n) + " declared points (wrong POINTS?)");
      const char* c = line.c_str();
      for (std::size_t k = 0; k < nvals; ++k) {
        char* endp = nullptr;
        vals[k] = std::strtod(c, &endp);
        if (endp == c)
          fail(ErrorCode::kParse, o + ": line " + std::to_string(ln) + ": expected " + std::to_string(nvals) + " numbers per point, got " + std::to_string(k));
        c = endp;
      }
      while (*c == ' ' || *c == '\t' || *c == '\r') ++c;
      if (*c != '\0') fail(ErrorCode::kParse, o + ": line " + std::to_string(ln) + ": more than " + std::to_string(nvals) + " values per point");
      cloud.xyz.push_back({f32(vals[first[static_cast<std::size_t>(ix)]]), f32(vals[first[static_cast<std::size_t>(iy)]]),
                           f32(vals[first[static_cast<std::size_t>(iz)]])});
      if (ic >= 0) {
        const double v = vals[first[static_cast<std::size_t>(ic)]];
        std::uint32_t u = 0;
        if (type[static_cast<std::size_t>(ic)] == 'F') {  // PCL packs 0x00RRGGBB into a float's bits
          const float fv = static_cast<float>(v);
          std::memcpy(&u, &fv, 4);
        } else {
          u = std::isfinite(v) && v >= 0 && v <= 4294967295.0 ? static_cast<std::uint32_t>(v) : 0u;
        }
        cloud.rgb.push_back(unpack(u));
      }
      ++i;
    }
    if (i < n) fail(ErrorCode::kParse, o + ": truncated: the header declares " + std::to_string(n) + " points, the file has " + std::to_string(i));
  }
  return cloud;
}

PointCloud read_pcd(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(ErrorCode::kIo, path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string s = ss.str();
  return parse_pcd(s, path);
}

void write_pcd(const std::string& path, const PointCloud& cloud, bool binary) {
  if (!cloud.rgb.empty() && cloud.rgb.size() != cloud.xyz.size())
    fail(ErrorCode::kSizeMismatch, "write_pcd: " + std::to_string(cloud.rgb.size()) + " colours for " + std::to_string(cloud.xyz.size()) + " points");
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) fail(ErrorCode::kIo, path + ": cannot open for writing");
  const bool col = !cloud.rgb.empty();
  f << "# .PCD v0.7 - semsafe-perceive: camera optical frame, metres\nVERSION 0.7\nFIELDS x y z" << (col ? " rgb" : "") << "\nSIZE 4 4 4"
    << (col ? " 4" : "") << "\nTYPE F F F" << (col ? " U" : "") << "\nCOUNT 1 1 1" << (col ? " 1" : "") << "\nWIDTH " << cloud.xyz.size()
    << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << cloud.xyz.size() << "\nDATA " << (binary ? "binary" : "ascii") << "\n";
  char buf[160];
  for (std::size_t i = 0; i < cloud.xyz.size(); ++i) {
    const auto& p = cloud.xyz[i];
    const std::uint32_t c = col ? (std::uint32_t{cloud.rgb[i][0]} << 16) | (std::uint32_t{cloud.rgb[i][1]} << 8) | cloud.rgb[i][2] : 0u;
    if (binary) {
      f.write(reinterpret_cast<const char*>(p.data()), 12);
      if (col) f.write(reinterpret_cast<const char*>(&c), 4);
    } else {
      int k = std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g", static_cast<double>(p[0]), static_cast<double>(p[1]), static_cast<double>(p[2]));
      if (col) k += std::snprintf(buf + k, sizeof buf - static_cast<std::size_t>(k), " %u", c);
      f.write(buf, k);
      f.put('\n');
    }
  }
  if (!f) fail(ErrorCode::kIo, path + ": write failed");
}

PointCloud read_point_cloud(const std::string& path) {
  const auto dot = path.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : path.substr(dot);
  if (ext == ".ply" || ext == ".PLY") return read_ply(path);
  if (ext == ".pcd" || ext == ".PCD") return read_pcd(path);
  fail(ErrorCode::kInvalidArgument, path + ": unknown point-cloud extension (expected .ply or .pcd)");
}

PointCloud depth_to_cloud(const CameraInfo& cam, const DepthImage& depth, const RgbImage* colour) {
  if (depth.width != cam.width || depth.height != cam.height || depth.z.size() != static_cast<std::size_t>(cam.width) * cam.height)
    fail(ErrorCode::kSizeMismatch, "depth_to_cloud: camera " + cam.name + ": depth image size differs from the calibration");
  if (colour && (colour->width != cam.width || colour->height != cam.height || colour->rgb.size() != depth.z.size() * 3))
    fail(ErrorCode::kSizeMismatch, "depth_to_cloud: camera " + cam.name + ": colour image size differs from the calibration");
  PointCloud c;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * cam.width + u;
      const float z = depth.z[i];
      if (!(z > 0) || !std::isfinite(z)) continue;
      double x, y;
      undistort(cam, u, v, x, y);
      // the pipeline's ray table holds float rays: use the same rounding
      c.xyz.push_back({static_cast<float>(x) * z, static_cast<float>(y) * z, z});
      if (colour) c.rgb.push_back({colour->rgb[3 * i], colour->rgb[3 * i + 1], colour->rgb[3 * i + 2]});
    }
  return c;
}

ProjectionStats cloud_to_images(const PointCloud& cloud, const CameraInfo& cam, DepthImage& depth, RgbImage& colour, const RgbImage* fallback_colour) {
  if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0) || !(cam.fy > 0))
    fail(ErrorCode::kInvalidArgument, "cloud_to_images: camera " + cam.name + ": invalid intrinsics");
  if (!cloud.rgb.empty() && cloud.rgb.size() != cloud.xyz.size())
    fail(ErrorCode::kSizeMismatch, "cloud_to_images: " + std::to_string(cloud.rgb.size()) + " colours for " + std::to_string(cloud.xyz.size()) + " points");
  const std::size_t N = static_cast<std::size_t>(cam.width) * cam.height;
  if (fallback_colour && (fallback_colour->width != cam.width || fallback_colour->height != cam.height || fallback_colour->rgb.size() != N * 3))
    fail(ErrorCode::kSizeMismatch, "cloud_to_images: camera " + cam.name + ": colour image size differs from the calibration");
  depth.width = colour.width = cam.width;
  depth.height = colour.height = cam.height;
  depth.z.assign(N, 0.0f);
  if (fallback_colour) colour.rgb = fallback_colour->rgb;
  else colour.rgb.assign(N * 3, 128);
  ProjectionStats st;
  st.points = static_cast<int>(cloud.xyz.size());
  const auto& D = cam.D;
  for (std::size_t i = 0; i < cloud.xyz.size(); ++i) {
    const auto& p = cloud.xyz[i];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      ++st.invalid;
      continue;
    }
    if (!(p[2] > 0)) {
      ++st.behind;
      continue;
    }
    const double x = static_cast<double>(p[0]) / p[2], y = static_cast<double>(p[1]) / p[2];
    const double r2 = x * x + y * y, rad = 1 + D[0] * r2 + D[1] * r2 * r2 + D[4] * r2 * r2 * r2;
    const double xd = x * rad + 2 * D[2] * x * y + D[3] * (r2 + 2 * x * x), yd = y * rad + D[2] * (r2 + 2 * y * y) + 2 * D[3] * x * y;
    const double uf = cam.fx * xd + cam.cx, vf = cam.fy * yd + cam.cy;
    if (!(uf > -0.5 && uf < cam.width - 0.5 && vf > -0.5 && vf < cam.height - 0.5)) {
      ++st.outside;
      continue;
    }
    const std::size_t k = static_cast<std::size_t>(std::lround(vf)) * cam.width + static_cast<std::size_t>(std::lround(uf));
    if (depth.z[k] > 0) {
      ++st.occluded;
      if (p[2] >= depth.z[k]) continue;  // z-buffer: the nearest point per pixel
    } else {
      ++st.projected;
    }
    depth.z[k] = p[2];
    if (!cloud.rgb.empty()) std::memcpy(&colour.rgb[3 * k], cloud.rgb[i].data(), 3);
  }
  if (st.projected == 0)
    fail(ErrorCode::kInvalidArgument, "cloud_to_images: camera " + cam.name + ": none of the " + std::to_string(st.points) +
                                          " points is finite and inside the image (" + std::to_string(st.invalid) + " not finite, " +
                                          std::to_string(st.behind) + " behind the camera, " + std::to_string(st.outside) + " outside the image)");
  return st;
}

}  // namespace semsafe::perception
