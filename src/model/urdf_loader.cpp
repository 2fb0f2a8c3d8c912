// URDF → Model through urdfdom.
//
// Every movable joint (revolute, continuous) becomes one semsafe link; links attached by fixed
// joints are merged into their moving parent (composite inertia, their frames and collision shapes
// carried over). Every URDF link also becomes a named frame. Collision geometry is converted
// conservatively: spheres stay spheres, a cylinder becomes the capsule that contains it, a box the
// capsule along its longest axis that contains it; meshes are skipped with a note (fit capsules to
// them with the geometry tools). Prismatic, floating and planar joints are rejected.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <urdf_parser/urdf_parser.h>

#include "semsafe/model.hpp"

namespace semsafe {
namespace {

Iso3 to_iso(const urdf::Pose& p) {
  double x, y, z, w;
  p.rotation.getQuaternion(x, y, z, w);
  Iso3 t = Iso3::Identity();
  t.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
  t.translation() = Vec3(p.position.x, p.position.y, p.position.z);
  return t;
}

struct Builder {
  const urdf::ModelInterface& urdf;
  const UrdfOptions& options;
  ModelDescription desc;

  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw Error(ErrorCode::kParse, "urdf " + urdf.getName() + ": " + where + ": " + what);
  }

  void add_shapes(const urdf::Link& link, int body, const Iso3& body_T_link) {
    int k = 0;
    for (const auto& col : link.collision_array) {
      const std::string name = link.name + "_collision" + std::to_string(k++);
      if (!col || !col->geometry) continue;
      const Iso3 T = body_T_link * to_iso(col->origin);
      CollisionShape s;
      s.name = name;
      switch (col->geometry->type) {
        case urdf::Geometry::SPHERE: {
          const auto& g = static_cast<const urdf::Sphere&>(*col->geometry);
          s.type = CollisionShape::Type::kSphere;
          s.a = s.b = T.translation();
          s.radius = g.radius;
          break;
        }
        case urdf::Geometry::CYLINDER: {
          const auto& g = static_cast<const urdf::Cylinder&>(*col->geometry);
          s.type = CollisionShape::Type::kCapsule;
          s.a = T * Vec3(0, 0, -0.5 * g.length);
          s.b = T * Vec3(0, 0, 0.5 * g.length);
          s.radius = g.radius;
          break;
        }
        case urdf::Geometry::BOX: {
          const auto& g = static_cast<const urdf::Box&>(*col->geometry);
          Vec3 h(0.5 * g.dim.x, 0.5 * g.dim.y, 0.5 * g.dim.z);
          int ax = 0;
          h.maxCoeff(&ax);
          Vec3 e = Vec3::Zero();
          e[ax] = h[ax];
          Vec3 rest = h;
          rest[ax] = 0.0;
          s.type = CollisionShape::Type::kCapsule;
          s.a = T * (-e);
          s.b = T * e;
          s.radius = rest.norm();
          desc.notes.push_back(name + ": box converted to a bounding capsule");
          break;
        }
        default:
          desc.notes.push_back(name + ": mesh collision geometry skipped (fit capsules to it with semsafe::geometry::fit_capsule)");
          continue;
      }
      if (body < 0) desc.base_collision.push_back(s);
      else desc.links[static_cast<std::size_t>(body)].collision.push_back(s);
    }
  }

  // Visits `link`, which is rigidly attached to semsafe body `body` (−1 = base) at body_T_link.
  void visit(const urdf::Link& link, int body, const Iso3& body_T_link) {
    desc.frames.push_back(FrameSpec{link.name, body, body_T_link});
    if (link.inertial && body >= 0) {
      Inertia in;
      in.mass = link.inertial->mass;
      const auto& i = *link.inertial;
      in.rotational << i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz;
      in = in.transformed(body_T_link * to_iso(i.origin));
      LinkSpec& L = desc.links[static_cast<std::size_t>(body)];
      L.inertia = L.inertia.mass > 0.0 ? L.inertia.combined(in) : in;
    } else if (link.inertial && body < 0 && link.inertial->mass > 0.0) {
      desc.notes.push_back("inertia of base link '" + link.name + "' ignored (fixed base)");
    }
    add_shapes(link, body, body_T_link);
    for (const auto& joint : link.child_joints) {
      const urdf::LinkConstSharedPtr child = urdf.getLink(joint->child_link_name);
      if (!child) fail("joint " + joint->name, "child link '" + joint->child_link_name + "' not found");
      const Iso3 X = body_T_link * to_iso(joint->parent_to_joint_origin_transform);
      switch (joint->type) {
        case urdf::Joint::FIXED:
          visit(*child, body, X);
          break;
        case urdf::Joint::REVOLUTE:
        case urdf::Joint::CONTINUOUS: {
          LinkSpec L;
          L.name = child->name;
          L.joint_name = joint->name;
          L.parent = body;
          L.joint_placement = X;
          L.axis = Vec3(joint->axis.x, joint->axis.y, joint->axis.z);
          L.continuous = joint->type == urdf::Joint::CONTINUOUS;
          if (!joint->limits) fail("joint " + joint->name, "has no <limit> (effort and velocity are required)");
          L.limits.position_min = L.continuous ? -INFINITY : joint->limits->lower;
          L.limits.position_max = L.continuous ? INFINITY : joint->limits->upper;
          L.limits.velocity_max = joint->limits->velocity;
          L.limits.torque_max = joint->limits->effort;
          L.limits.acceleration_max = options.acceleration_limit;
          L.armature = options.armature;
          desc.links.push_back(L);
          const int id = static_cast<int>(desc.links.size()) - 1;
          visit(*child, id, Iso3::Identity());
          if (!(desc.links[static_cast<std::size_t>(id)].inertia.mass > 0.0))
            fail("link " + child->name, "moving link (with its fixed children) has no mass");
          break;
        }
        case urdf::Joint::PRISMATIC:
          fail("joint " + joint->name, "unsupported joint type 'prismatic' (semsafe supports revolute, continuous, fixed)");
        case urdf::Joint::FLOATING:
          fail("joint " + joint->name, "unsupported joint type 'floating' (semsafe supports revolute, continuous, fixed)");
        case urdf::Joint::PLANAR:
          fail("joint " + joint->name, "unsupported joint type 'planar' (semsafe supports revolute, continuous, fixed)");
        default:
          fail("joint " + joint->name, "unknown joint type");
      }
    }
  }
};

}  // namespace

namespace {

// Offset of the first byte that is not part of well-formed UTF-8 (RFC 3629: no overlong forms,
// no surrogates, nothing above U+10FFFF) or is a NUL, else npos. TinyXML 2.6 (under urdfdom)
// steps over a multi-byte sequence by its lead byte's length without looking at the bytes, so a
// truncated sequence before the end of the text makes it read past the buffer (found by
// tests/capi/fuzz/fuzz_urdf); such text is rejected before it reaches the parser.
std::size_t invalid_utf8_at(const std::string& s) noexcept {
  const auto* b = reinterpret_cast<const unsigned char*>(s.data());
  const std::size_t n = s.size();
  for (std::size_t i = 0; i < n;) {
    const unsigned c = b[i];
    if (c == 0) return i;
    if (c < 0x80) {
      ++i;
      continue;
    }
    std::size_t len = 0;
    unsigned lo = 0x80, hi = 0xBF;  // allowed range of the second byte
    if (c >= 0xC2 && c <= 0xDF) len = 2;
    else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
      if (c == 0xE0) lo = 0xA0;  // overlong
      if (c == 0xED) hi = 0x9F;  // surrogates
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
      if (c == 0xF0) lo = 0x90;  // overlong
      if (c == 0xF4) hi = 0x8F;  // above U+10FFFF
    } else {
      return i;  // a continuation byte, an overlong lead or 0xF5..0xFF
    }
    if (i + len > n) return i;
    if (b[i + 1] < lo || b[i + 1] > hi) return i;
    for (std::size_t k = 2; k < len; ++k)
      if (b[i + k] < 0x80 || b[i + k] > 0xBF) return i;
    i += len;
  }
  return std::string::npos;
}

// urdfdom's XML reader recurses once per element level: a document nested deep enough overflows
// the stack (a crash, not an error). Robot descriptions nest about 6 levels (robot, link, visual,
// geometry, mesh); the reader is given none deeper than this, nor more text than kMaxUrdfBytes.
constexpr int kMaxUrdfDepth = 64;
constexpr std::size_t kMaxUrdfBytes = std::size_t{32} << 20;

// The byte offset of the first element nested deeper than max_depth, or npos: one linear pass,
// no stack. It must never count less than the XML reader (TinyXML under urdfdom) nests: comments
// end at "-->" as there; any other "<!" or "<?" construct (CDATA, DOCTYPE, processing
// instructions) ends at its first '>', as TinyXML ends an unknown construct — a processing
// instruction holding "<a><a>…" is elements to TinyXML past its first '>' (a scan that skipped to
// "?>" let such a document crash the process). Quoted attribute values may hold '>' and '/', as
// TinyXML reads them. Malformed text (an unterminated tag) ends the scan: the reader reports it.
std::size_t too_deep_at(const std::string& x, int max_depth) {
  constexpr std::size_t npos = std::string::npos;
  const std::size_t n = x.size();
  int depth = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (x[i] != '<') continue;
    std::size_t j;
    if (x.compare(i, 4, "<!--") == 0) {
      j = x.find("-->", i + 4);
      if (j != npos) j += 2;
    } else if (i + 1 < n && (x[i + 1] == '!' || x[i + 1] == '?')) {
      j = x.find('>', i);
    } else if (i + 1 < n && x[i + 1] == '/') {
      --depth;
      j = x.find('>', i);
    } else {
      char quote = 0;
      for (j = i + 1; j < n; ++j) {
        const char c = x[j];
        if (quote != 0) {
          if (c == quote) quote = 0;
        } else if (c == '"' || c == '\'') {
          quote = c;
        } else if (c == '>') {
          break;
        }
      }
      if (j < n && x[j - 1] != '/' && ++depth > max_depth) return i;
    }
    if (j == npos || j >= n) return npos;
    i = j;
  }
  return npos;
}

}  // namespace

Model Model::from_urdf_string(const std::string& xml, const UrdfOptions& options) {
  if (const std::size_t at = invalid_utf8_at(xml); at != std::string::npos)
    throw Error(ErrorCode::kParse, "urdf: byte " + std::to_string(at) + " is " +
                                       (xml[at] == '\0' ? std::string("a NUL") : std::string("not valid UTF-8")) +
                                       " (URDF text must be UTF-8 without NUL bytes)");
  if (xml.size() > kMaxUrdfBytes)
    throw Error(ErrorCode::kCapacity, "urdf: " + std::to_string(xml.size()) + " bytes, more than the " + std::to_string(kMaxUrdfBytes) +
                                          " a robot description may have");
  if (xml.find("<robot") == std::string::npos) throw Error(ErrorCode::kParse, "urdf: no <robot> element");
  if (const std::size_t at = too_deep_at(xml, kMaxUrdfDepth); at != std::string::npos)
    throw Error(ErrorCode::kParse, "urdf: byte " + std::to_string(at) + ": elements nested deeper than " + std::to_string(kMaxUrdfDepth) +
                                       " levels (robot descriptions need about 6)");
  const urdf::ModelInterfaceSharedPtr urdf = urdf::parseURDF(xml);
  if (!urdf) throw Error(ErrorCode::kParse, "urdf: urdfdom could not parse the document (malformed XML or URDF)");
  urdf::LinkConstSharedPtr root = urdf->getRoot();
  if (!options.base_link.empty()) {
    root = urdf->getLink(options.base_link);
    if (!root) throw Error(ErrorCode::kParse, "urdf " + urdf->getName() + ": base link '" + options.base_link + "' not found");
  }
  if (!root) throw Error(ErrorCode::kParse, "urdf " + urdf->getName() + ": no root link");
  Builder b{*urdf, options, {}};
  b.desc.name = urdf->getName();
  b.visit(*root, -1, Iso3::Identity());
  if (b.desc.links.empty()) throw Error(ErrorCode::kParse, "urdf " + urdf->getName() + ": no revolute or continuous joints");
  bool has_base = false;
  for (const FrameSpec& f : b.desc.frames) has_base = has_base || f.name == "base";
  if (!has_base) b.desc.frames.push_back(FrameSpec{"base", -1, Iso3::Identity()});
  return Model(std::move(b.desc));
}

Model Model::from_urdf_file(const std::string& path, const UrdfOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorCode::kIo, "cannot open '" + path + "'");
  std::ostringstream s;
  s << in.rdbuf();
  try {
    return from_urdf_string(s.str(), options);
  } catch (const Error& e) {
    throw Error(e.code(), path + ": " + e.what());
  }
}

}  // namespace semsafe
