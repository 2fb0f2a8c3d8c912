// PLY point clouds: reader (ascii, binary_little_endian), writer, and the projection of a
// camera-frame cloud into the camera's depth / colour images (the pipeline's input).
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

double read_le(const unsigned char* p, PType t) {
  static_assert(std::endian::native == std::endian::little, "PLY binary reader assumes a little-endian host");
  switch (t) {
    case PType::kI8: return static_cast<double>(static_cast<std::int8_t>(p[0]));
    case PType::kU8: return static_cast<double>(p[0]);
    case PType::kI16: {
      std::int16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case PType::kU16: {
      std::uint16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case PType::kI32: {
      std::int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case PType::kU32: {
      std::uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case PType::kF32: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case PType::kF64: {
      double v;
      std::memcpy(&v, p, 8);
      return v;
    }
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
