// Peer depth renderer: the synthetic world as a MuJoCo model (MJCF generated here), rendered
// offscreen by MuJoCo's OpenGL renderer in a headless EGL context (Mesa, surfaceless platform).
// Independent of the exact CPU ray-caster (synth.cpp): rasterised triangles (MuJoCo's convex
// hull of each object's vertices, tessellated capsules) and the depth buffer, so the two agree
// only if both are right.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>

#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"

#if SEMSAFE_PERCEPTION_WITH_MUJOCO
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <mujoco/mujoco.h>
#include <unistd.h>
#endif

namespace semsafe::perception {

#if !SEMSAFE_PERCEPTION_WITH_MUJOCO

bool mujoco_renderer_built() noexcept { return false; }
DepthImage render_depth_mujoco(const SynthWorld&, const CameraInfo&, const Iso3&) {
  throw Error(ErrorCode::kInvalidArgument, "render_depth_mujoco: built without MuJoCo/EGL (libmujoco-dev, libegl-dev, libopengl-dev not found)");
}

#else

bool mujoco_renderer_built() noexcept { return true; }

namespace {

[[noreturn]] void fail(const std::string& msg) { throw Error(ErrorCode::kIo, "render_depth_mujoco: " + msg); }

std::string hex(EGLint e) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04x", static_cast<unsigned>(e));
  return b;
}

// One surfaceless EGL display + OpenGL (compatibility) context per process, created on first use.
struct Egl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  std::string error;  // why it could not be created ("" = fine)
};

Egl& egl() {
  static Egl e;
  static std::once_flag once;
  std::call_once(once, [] {
    auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (!get_display) {
      e.error = "EGL: eglGetPlatformDisplayEXT is not available (no EGL_EXT_platform_base)";
      return;
    }
    e.display = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    EGLint major = 0, minor = 0;
    if (e.display == EGL_NO_DISPLAY || !eglInitialize(e.display, &major, &minor)) {
      e.error = "EGL: no surfaceless Mesa display (eglInitialize error " + hex(eglGetError()) + ")";
      return;
    }
    const EGLint attr[] = {EGL_RED_SIZE,          8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8, EGL_ALPHA_SIZE, 8, EGL_DEPTH_SIZE, 24,
                           EGL_STENCIL_SIZE,      8, EGL_COLOR_BUFFER_TYPE, EGL_RGB_BUFFER, EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
                           EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLConfig cfg{};
    EGLint n = 0;
    if (!eglChooseConfig(e.display, attr, &cfg, 1, &n) || n < 1) {
      e.error = "EGL: no RGBA8/depth24 OpenGL config (error " + hex(eglGetError()) + ")";
      return;
    }
    if (!eglBindAPI(EGL_OPENGL_API)) {
      e.error = "EGL: eglBindAPI(EGL_OPENGL_API) failed (" + hex(eglGetError()) + ")";
      return;
    }
    e.context = eglCreateContext(e.display, cfg, EGL_NO_CONTEXT, nullptr);
    if (e.context == EGL_NO_CONTEXT) e.error = "EGL: eglCreateContext failed (" + hex(eglGetError()) + ")";
  });
  return e;
}

void vec(std::ostream& o, const Vec3& v) { o << v.x() << ' ' << v.y() << ' ' << v.z(); }

std::string mjcf(const SynthWorld& w, const CameraInfo& cam, const Iso3& T, double znear, double zfar) {
  std::ostringstream o;
  o.precision(17);
  const double fovy = 2.0 * std::atan(0.5 * cam.height / cam.fy) * 180.0 / M_PI;
  o << "<mujoco model=\"semsafe_synth\">\n"
    << "  <option><flag contact=\"disable\" gravity=\"disable\"/></option>\n"
    << "  <statistic extent=\"1\" center=\"0 0 0\"/>\n"
    << "  <visual><global offwidth=\"" << cam.width << "\" offheight=\"" << cam.height << "\"/>"
    << "<quality offsamples=\"0\" numslices=\"64\" numstacks=\"32\" numquads=\"1\"/>"
    << "<map znear=\"" << znear << "\" zfar=\"" << zfar << "\"/></visual>\n  <asset>\n";
  for (std::size_t k = 0; k < w.objects.size(); ++k) {
    o << "    <mesh name=\"obj" << k << "\" vertex=\"";
    const auto& s = w.objects[k].shape;
    for (int i = 0; i < s.num_vertices(); ++i) {
      vec(o, s.vertex(i));
      o << ' ';
    }
    o << "\"/>\n";
  }
  o << "  </asset>\n  <worldbody>\n";
  // the floor (the ray-caster's infinite plane) and the table top (a 1 mm slab under its rectangle)
  const double floor_z = w.table_height - w.floor_drop;
  o << "    <geom name=\"floor\" type=\"box\" pos=\"0 0 " << floor_z - 0.01 << "\" size=\"100 100 0.01\" rgba=\"0.3 0.3 0.32 1\"/>\n";
  const Vec3 tc = 0.5 * (w.table_min + w.table_max), th = 0.5 * (w.table_max - w.table_min);
  o << "    <geom name=\"table\" type=\"box\" pos=\"" << tc.x() << ' ' << tc.y() << ' ' << w.table_height - 0.0005 << "\" size=\"" << th.x() << ' '
    << th.y() << " 0.0005\" rgba=\"0.76 0.66 0.52 1\"/>\n";
  for (std::size_t k = 0; k < w.objects.size(); ++k) {
    const Vec3& c = w.objects[k].colour;
    o << "    <geom type=\"mesh\" mesh=\"obj" << k << "\" rgba=\"" << c.x() << ' ' << c.y() << ' ' << c.z() << " 1\"/>\n";
  }
  for (const geometry::Capsule& c : w.robot) {
    if ((c.b - c.a).norm() < 1e-9) {
      o << "    <geom type=\"sphere\" pos=\"";
      vec(o, c.a);
      o << "\" size=\"" << c.radius << "\" rgba=\"0.62 0.66 0.72 1\"/>\n";
    } else {
      o << "    <geom type=\"capsule\" fromto=\"";
      vec(o, c.a);
      o << ' ';
      vec(o, c.b);
      o << "\" size=\"" << c.radius << "\" rgba=\"0.62 0.66 0.72 1\"/>\n";
    }
  }
  // MuJoCo cameras look along −z with +y up: x = the optical x, y = −(optical y)
  const Mat3 R = T.linear();
  o << "    <camera name=\"cam\" pos=\"";
  vec(o, T.translation());
  o << "\" xyaxes=\"";
  vec(o, R.col(0));
  o << ' ';
  vec(o, Vec3(-R.col(1)));
  o << "\" fovy=\"" << fovy << "\"/>\n  </worldbody>\n</mujoco>\n";
  return o.str();
}

}  // namespace

DepthImage render_depth_mujoco(const SynthWorld& world, const CameraInfo& cam, const Iso3& world_T_camera) {
  if (cam.width <= 0 || cam.height <= 0 || !(cam.fx > 0) || !(cam.fy > 0))
    throw Error(ErrorCode::kInvalidArgument, "render_depth_mujoco: camera " + cam.name + ": invalid intrinsics");
  if (std::abs(cam.fx - cam.fy) > 1e-9 * cam.fx || std::abs(cam.cx - 0.5 * (cam.width - 1)) > 1e-9 || std::abs(cam.cy - 0.5 * (cam.height - 1)) > 1e-9)
    throw Error(ErrorCode::kInvalidArgument, "render_depth_mujoco: camera " + cam.name +
                                                 ": MuJoCo cameras need fx == fy and the principal point at the image centre");
  static std::mutex mu;  // one EGL context: one render at a time
  std::lock_guard<std::mutex> lock(mu);
  Egl& e = egl();
  if (!e.error.empty()) fail(e.error);
  if (!eglMakeCurrent(e.display, EGL_NO_SURFACE, EGL_NO_SURFACE, e.context))
    fail("EGL: eglMakeCurrent without a surface failed (" + hex(eglGetError()) + ", EGL_KHR_surfaceless_context missing?)");
  const double znear = 0.02, zfar = 20.0;  // metres (statistic extent = 1)
  const std::string xml = mjcf(world, cam, world_T_camera, znear, zfar);
  const std::string path = (std::filesystem::temp_directory_path() / ("semsafe_mjcf_" + std::to_string(::getpid()) + ".xml")).string();
  {
    std::ofstream f(path, std::ios::trunc);
    f << xml;
    if (!f) fail(path + ": cannot write the MJCF");
  }
  char err[1000] = "";
  mjModel* m = mj_loadXML(path.c_str(), nullptr, err, sizeof err);
  std::filesystem::remove(path);
  if (!m) fail(std::string("MuJoCo rejected the generated model: ") + err);
  mjData* d = mj_makeData(m);
  mj_forward(m, d);
  mjrContext con;
  mjr_defaultContext(&con);
  mjr_makeContext(m, &con, mjFONTSCALE_100);
  mjvScene scn;
  mjv_defaultScene(&scn);
  mjv_makeScene(m, &scn, 2000);
  auto cleanup = [&] {
    mjv_freeScene(&scn);
    mjr_freeContext(&con);
    mj_deleteData(d);
    mj_deleteModel(m);
  };
  if (con.offWidth < cam.width || con.offHeight < cam.height) {
    cleanup();
    fail("offscreen buffer " + std::to_string(con.offWidth) + "×" + std::to_string(con.offHeight) + " smaller than the image");
  }
  mjr_setBuffer(mjFB_OFFSCREEN, &con);
  mjvCamera vc;
  mjv_defaultCamera(&vc);
  vc.type = mjCAMERA_FIXED;
  vc.fixedcamid = 0;
  mjvOption opt;
  mjv_defaultOption(&opt);
  mjv_updateScene(m, d, &opt, nullptr, &vc, mjCAT_ALL, &scn);
  const mjrRect vp = {0, 0, cam.width, cam.height};
  mjr_render(vp, &scn, &con);
  std::vector<float> buf(static_cast<std::size_t>(cam.width) * cam.height);
  mjr_readPixels(nullptr, buf.data(), vp, &con);
  cleanup();
  // depth buffer b ∈ [0, 1] → z-depth: b = (1/n − 1/z) / (1/n − 1/f); rows bottom-up → flip
  DepthImage out;
  out.width = cam.width;
  out.height = cam.height;
  out.z.assign(buf.size(), 0.0f);
  for (int r = 0; r < cam.height; ++r)
    for (int u = 0; u < cam.width; ++u) {
      const double b = buf[static_cast<std::size_t>(r) * cam.width + u];
      if (!(b < 1.0)) continue;  // nothing drawn
      const double z = 1.0 / (1.0 / znear - b * (1.0 / znear - 1.0 / zfar));
      if (z < cam.min_depth || z > cam.max_depth) continue;
      out.z[static_cast<std::size_t>(cam.height - 1 - r) * cam.width + u] = static_cast<float>(z);
    }
  return out;
}

#endif

}  // namespace semsafe::perception
