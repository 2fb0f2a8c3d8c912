// Point-cloud input (recorded PLY/PCD point clouds): a cloud written from a recorded (PNG)
// depth frame — PLY ascii / binary_little_endian with float and double coordinates, PCD ascii /
// binary — read back and projected into the camera reproduces the depth and colour images bit
// for bit and so the PNG path's detections; the projection (forward plumb_bob) inverts the pipeline's ray table
// (fixed-point inverse) on a distorted camera; malformed files give clear errors, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "semsafe/error.hpp"
#include "semsafe/perception/perception.hpp"
#include "paths.hpp"

using namespace semsafe;
using namespace semsafe::perception;

namespace {

const Cell& cell() {
  static const Cell c = Cell::from_json_file(semsafe::testing::model_path("cells/dual_ur.json"));
  return c;
}

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// The message of the semsafe::Error `f` throws ("" when it does not throw; other exceptions
// propagate and fail the test).
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(PerceptionCloud, PlyAndPcdFromRecordedDepthGiveTheSameImagesAndDetectionsAsPng) {
  const auto dir = std::filesystem::temp_directory_path() / ("semsafe_perc_ply_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const semantics::Scene task =
      semantics::load_scene_file(semsafe::testing::model_path("scenes/table4_electronics.json"), semantics::SceneLimits::for_cell(cell()));
  const SynthWorld w = world_from_scene(cell(), task, default_joint_states(), 4);
  NoiseParams np;
  const SyntheticFrame f = render_frame(cell(), w, default_cameras(), &np, 33);
  // the PNG (recorded) path
  std::vector<CameraInfo> cams = f.cameras;
  std::vector<RgbImage> col;
  std::vector<DepthImage> dep;
  for (std::size_t c = 0; c < cams.size(); ++c) {
    const std::string base = (dir / cams[c].name).string();
    write_png_rgb(base + ".color.png", f.renders[c].colour);
    write_png_depth(base + ".depth.png", f.renders[c].depth, cams[c].depth_scale);
    col.push_back(read_png_rgb(base + ".color.png"));
    dep.push_back(read_png_depth(base + ".depth.png", cams[c].depth_scale));
  }
  // the PLY path: one cloud per camera (camera frame), three encodings
  struct Variant {
    const char* name;
    PlyFormat fmt;
    bool dbl;
    int pcd;  // 0: PLY, 1: PCD ascii, 2: PCD binary
  };
  const Variant variants[] = {{"ascii", PlyFormat::kAscii, false, 0},
                              {"binary_float", PlyFormat::kBinaryLittleEndian, false, 0},
                              {"binary_double", PlyFormat::kBinaryLittleEndian, true, 0},
                              {"pcd_ascii", PlyFormat::kAscii, false, 1},
                              {"pcd_binary", PlyFormat::kAscii, false, 2}};
  std::vector<RgbImage> pcol(cams.size());
  std::vector<DepthImage> pdep(cams.size());
  for (const Variant& v : variants) {
    for (std::size_t c = 0; c < cams.size(); ++c) {
      const std::string path = (dir / (cams[c].name + "." + v.name + (v.pcd ? ".pcd" : ".ply"))).string();
      const PointCloud cloud = depth_to_cloud(cams[c], dep[c], &col[c]);
      if (v.pcd) write_pcd(path, cloud, v.pcd == 2);
      else write_ply(path, cloud, v.fmt, v.dbl);
      const PointCloud back = read_point_cloud(path);
      ASSERT_EQ(back.xyz.size(), cloud.xyz.size()) << v.name;
      ASSERT_EQ(back.rgb.size(), cloud.rgb.size()) << v.name;
      EXPECT_EQ(std::memcmp(back.xyz.data(), cloud.xyz.data(), cloud.xyz.size() * sizeof(cloud.xyz[0])), 0) << v.name << ": coordinates differ";
      const ProjectionStats ps = cloud_to_images(back, cams[c], pdep[c], pcol[c]);
      EXPECT_EQ(ps.projected, static_cast<int>(cloud.xyz.size())) << v.name;
      EXPECT_EQ(ps.occluded, 0) << v.name;
      int depth_diff = 0, colour_diff = 0, valid = 0;
      for (std::size_t i = 0; i < dep[c].z.size(); ++i) {
        const float a = dep[c].z[i] > 0 ? dep[c].z[i] : 0.0f;
        valid += a > 0;
        depth_diff += std::memcmp(&a, &pdep[c].z[i], sizeof(float)) != 0;
        if (a > 0) colour_diff += std::memcmp(&col[c].rgb[3 * i], &pcol[c].rgb[3 * i], 3) != 0;
      }
      EXPECT_GT(valid, 100000) << cams[c].name;
      EXPECT_EQ(depth_diff, 0) << v.name << " " << cams[c].name;
      EXPECT_EQ(colour_diff, 0) << v.name << " " << cams[c].name;
      // pixels without a point get the fallback (grey): the pipeline never reads them (depth 0)
    }
  }
  std::vector<CameraView> views, pviews;
  for (std::size_t c = 0; c < cams.size(); ++c) {
    views.push_back({&cams[c], &col[c], &dep[c]});
    pviews.push_back({&cams[c], &pcol[c], &pdep[c]});
  }
  Perceiver a(cell(), cams, load_classifier(default_classifier_path()), {}, &task);
  Perceiver b(cell(), cams, load_classifier(default_classifier_path()), {}, &task);
  const std::vector<Detection> da = a.process(views, w.q);
  const std::vector<Detection>& db = b.process(pviews, w.q);
  ASSERT_EQ(da.size(), db.size());
  ASSERT_GE(da.size(), 2u);  // laptop and phone (the held cup and funnel are removed as robot)
  EXPECT_EQ(a.stats().points, b.stats().points);
  for (std::size_t k = 0; k < da.size(); ++k) {
    EXPECT_EQ(da[k].voxels, db[k].voxels);
    EXPECT_EQ(da[k].cls, db[k].cls);
    EXPECT_EQ(da[k].attributes.bits, db[k].attributes.bits);
    ASSERT_EQ(da[k].hull.num_vertices(), db[k].hull.num_vertices());
    for (int i = 0; i < da[k].hull.num_vertices(); ++i) EXPECT_EQ((da[k].hull.vertex(i) - db[k].hull.vertex(i)).norm(), 0.0);
  }
  // and the PLY frame meets the ground truth like the PNG frame
  const EvalResult e = evaluate(w, db, f.instances());
  EXPECT_EQ(e.detected, e.gt_objects);
  EXPECT_EQ(e.hazard_recalled, e.gt_hazardous);
  EXPECT_EQ(e.contained, e.detected);
  std::filesystem::remove_all(dir);
}

TEST(PerceptionPly, ProjectionInvertsTheRayTableOfADistortedCamera) {
  // A depth image on a camera with plumb_bob distortion → cloud (fixed-point undistortion) →
  // projection (forward model): every pixel lands where it came from.
  CameraInfo cam = look_at_camera("dist", 160, 120, 140.0, Vec3(0.6, -0.6, 0.7), Vec3(0.6, 0.0, 0.0));
  cam.D = {-0.12, 0.03, 0.0015, -0.001, 0.002};
  DepthImage d;
  d.width = cam.width;
  d.height = cam.height;
  d.z.resize(static_cast<std::size_t>(cam.width) * cam.height);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) d.z[static_cast<std::size_t>(v) * cam.width + u] = static_cast<float>(0.8 + 0.001 * u + 0.0007 * v);
  d.z[5] = 0.0f;                                         // invalid pixels stay invalid
  d.z[17] = std::numeric_limits<float>::quiet_NaN();
  const PointCloud c = depth_to_cloud(cam, d, nullptr);
  EXPECT_EQ(c.xyz.size(), d.z.size() - 2);
  DepthImage back;
  RgbImage rgb;
  const ProjectionStats ps = cloud_to_images(c, cam, back, rgb);
  EXPECT_EQ(ps.projected, static_cast<int>(c.xyz.size()));
  EXPECT_EQ(ps.outside, 0);
  int wrong = 0;
  for (std::size_t i = 0; i < d.z.size(); ++i) wrong += (i == 5 || i == 17) ? back.z[i] != 0.0f : back.z[i] != d.z[i];
  EXPECT_EQ(wrong, 0);
  // the same cloud on the ideal lens lands elsewhere (the distortion is not a no-op here)
  CameraInfo ideal = cam;
  ideal.D = {};
  DepthImage moved;
  cloud_to_images(c, ideal, moved, rgb);
  int differ = 0;
  for (std::size_t i = 0; i < d.z.size(); ++i) differ += moved.z[i] != back.z[i];
  EXPECT_GT(differ, static_cast<int>(d.z.size() / 4));
  // a point behind the camera or outside the image is counted, not drawn
  PointCloud odd;
  odd.xyz = {{0.0f, 0.0f, -1.0f}, {5.0f, 0.0f, 1.0f}, {0.0f, 0.0f, 1.0f}};
  const ProjectionStats po = cloud_to_images(odd, ideal, moved, rgb);
  EXPECT_EQ(po.behind, 1);
  EXPECT_EQ(po.outside, 1);
  EXPECT_EQ(po.projected, 1);
}

TEST(PerceptionPly, MalformedFilesGiveClearErrors) {
  const std::string hdr3 = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {"", "no \"ply\" magic"},
      {"PLY\nformat ascii 1.0\n", "no \"ply\" magic"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n0 0 1\n", "no end_header"},
      {"ply\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 1\n", "no format line"},
      {"ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "binary_big_endian"},
      {"ply\nformat ascii 2.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 1\n", "version"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n", "lacks one of the properties x, y, z"},
      {"ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n", "declares no vertex element"},
      {"ply\nformat ascii 1.0\nelement vertex -3\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "non-negative integer count"},
      {"ply\nformat ascii 1.0\nelement vertex abc\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "non-negative integer count"},
      {"ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n", "exceeds"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty uchar x\nproperty float y\nproperty float z\nend_header\n1 0 1\n", "must be float or double"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nend_header\n0 0 1 3\n",
       "needs all of red, green, blue"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n", "unknown property type"},
      {"ply\nformat ascii 1.0\nproperty float x\nend_header\n", "property before any element"},
      {"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header", "nothing after end_header"},
      {hdr3 + "0 0 1\n0 0 1\n", "truncated: the header declares 3 vertices, the file has 2"},
      {hdr3 + "0 0 1\n0 0 1\n0 0 1\n0 0 1\n", "data after the 3 declared vertices"},
      {hdr3 + "0 0 1\n0 0\n0 0 1\n", "expected 3 numbers per vertex, got 2"},
      {hdr3 + "0 0 1\n0 0 abc\n0 0 1\n", "expected 3 numbers per vertex, got 2"},
      {hdr3 + "0 0 1\n0 0 1 7\n0 0 1\n", "more than 3 values per vertex"},
  };
  for (const Case& c : cases) {
    const std::string msg = error_of([&] { parse_ply(c.text, "case.ply"); });
    EXPECT_NE(msg.find(c.expect), std::string::npos) << "case:\n" << c.text << "\n→ \"" << msg << "\"";
    EXPECT_NE(msg.find("case.ply"), std::string::npos) << msg;  // names the file
  }
  // binary: truncated data and data beyond the declared count
  auto binary = [](int declared, int actual) {
    std::string s = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(declared) +
                    "\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
    for (int i = 0; i < actual; ++i) {
      const float p[3] = {0.01f * static_cast<float>(i), 0.0f, 1.0f};
      s.append(reinterpret_cast<const char*>(p), sizeof p);
    }
    return s;
  };
  EXPECT_NE(error_of([&] { parse_ply(binary(10, 5), "b.ply"); }).find("truncated: the header declares 10 vertices (120 bytes), 60 bytes follow"),
            std::string::npos)
      << error_of([&] { parse_ply(binary(10, 5), "b.ply"); });
  EXPECT_NE(error_of([&] { parse_ply(binary(4, 5), "b.ply"); }).find("12 bytes after the 4 declared vertices"), std::string::npos);
  EXPECT_EQ(parse_ply(binary(5, 5)).xyz.size(), 5u);
  // NaN-only and empty clouds parse (organised clouds mark holes with NaN) but are a failed frame
  const CameraInfo cam = look_at_camera("c", 64, 48, 60.0, Vec3(0.6, -0.5, 0.6), Vec3(0.6, 0, 0));
  DepthImage d;
  RgbImage rgb;
  const PointCloud nan_only = parse_ply(hdr3 + "nan nan nan\nnan 0 1\n0 nan nan\n");
  EXPECT_EQ(nan_only.xyz.size(), 3u);
  std::string msg = error_of([&] { cloud_to_images(nan_only, cam, d, rgb); });
  EXPECT_NE(msg.find("none of the 3 points is finite and inside the image (3 not finite"), std::string::npos) << msg;
  const PointCloud empty = parse_ply("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n");
  EXPECT_TRUE(empty.xyz.empty());
  EXPECT_NE(error_of([&] { cloud_to_images(empty, cam, d, rgb); }).find("none of the 0 points"), std::string::npos);
  EXPECT_NE(error_of([&] { read_ply("/nonexistent/cloud.ply"); }).find("/nonexistent/cloud.ply: cannot open"), std::string::npos);
  // a wrong-size fallback colour image
  RgbImage small;
  small.width = 2;
  small.height = 2;
  small.rgb.assign(12, 0);
  EXPECT_NE(error_of([&] { cloud_to_images(parse_ply(binary(5, 5)), cam, d, rgb, &small); }).find("colour image size"), std::string::npos);
}

TEST(PerceptionPcd, MalformedFilesGiveClearErrors) {
  const std::string h = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\n";
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {"", "no DATA line"},
      {h, "no DATA line"},
      {h + "DATA binary_compressed\n", "binary_compressed is not supported"},
      {h + "DATA hex\n", "unknown DATA"},
      {"VERSION 0.7\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "no FIELDS"},
      {"FIELDS x y z\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "needs SIZE and TYPE"},
      {"FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "different lengths"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "needs WIDTH, HEIGHT and POINTS"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nHEIGHT 2\nPOINTS 3\nDATA ascii\n", "WIDTH × HEIGHT = 4 but POINTS = 3"},
      {"FIELDS x y intensity\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "lack one of x, y, z"},
      {"FIELDS x y z\nSIZE 4 4 2\nTYPE F F U\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "must be a single float or double"},
      {"FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "float SIZE must be 4 or 8"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1\n", "expected F, U or I"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH -1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n", "non-negative integer"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 100000000\nHEIGHT 1\nPOINTS 100000000\nDATA ascii\n", "exceeds 5e7"},
      {"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nVIEWPOINT 0.1 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n0 0 1\n", "VIEWPOINT is not the identity"},
      {"FIELDS x y z rgb\nSIZE 4 4 4 2\nTYPE F F F U\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n0 0 1 5\n", "one packed 4-byte value"},
      {"FOO 1\n", "unknown header keyword"},
      {h + "DATA ascii\n0 0 1\n0 0 1\n", "truncated: the header declares 3 points, the file has 2"},
      {h + "DATA ascii\n0 0 1\n0 0 1\n0 0 1\n0 0 1\n", "data after the 3 declared points"},
      {h + "DATA ascii\n0 0 1\n0 0\n0 0 1\n", "expected 3 numbers per point, got 2"},
      {h + "DATA ascii\n0 0 1\n0 0 1 1\n0 0 1\n", "more than 3 values per point"},
      {h + "DATA binary\n" + std::string(24, '\0'), "truncated: the header declares 3 points (36 bytes), 24 bytes follow"},
      {h + "DATA binary\n" + std::string(40, '\0'), "4 bytes after the 3 declared points"},
  };
  for (const Case& c : cases) {
    const std::string msg = error_of([&] { parse_pcd(c.text, "case.pcd"); });
    EXPECT_NE(msg.find(c.expect), std::string::npos) << "case:\n" << c.text << "\n→ \"" << msg << "\"";
    EXPECT_NE(msg.find("case.pcd"), std::string::npos) << msg;
  }
  // good files: other fields skipped (intensity, a 3-count normal), packed rgb unpacked
  const PointCloud a = parse_pcd("FIELDS x y z normal intensity rgb\nSIZE 4 4 8 4 2 4\nTYPE F F F F U U\nCOUNT 1 1 1 3 1 1\nWIDTH 2\nHEIGHT 1\n"
                                 "POINTS 2\nDATA ascii\n0.1 0.2 1.5 0 0 1 7 16711935\nnan nan nan 0 0 1 7 255\n");
  ASSERT_EQ(a.xyz.size(), 2u);
  EXPECT_FLOAT_EQ(a.xyz[0][2], 1.5f);
  EXPECT_TRUE(std::isnan(a.xyz[1][0]));
  EXPECT_EQ(a.rgb[0][0], 255);  // 0xFF00FF
  EXPECT_EQ(a.rgb[0][1], 0);
  EXPECT_EQ(a.rgb[0][2], 255);
  EXPECT_NE(error_of([&] { read_point_cloud("/tmp/cloud.xyz"); }).find("unknown point-cloud extension"), std::string::npos);
}

TEST(PerceptionCloud, NeverCrashesOnDamagedFiles) {
  // Every truncation of a small valid file, and seeded random byte damage, of both encodings:
  // each parse either succeeds or throws semsafe::Error (anything else fails the test).
  const auto dir = std::filesystem::temp_directory_path() / ("semsafe_perc_plyfuzz_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  PointCloud c;
  for (int i = 0; i < 20; ++i) {
    c.xyz.push_back({0.01f * static_cast<float>(i), -0.02f * static_cast<float>(i), 1.0f + 0.001f * static_cast<float>(i)});
    c.rgb.push_back({static_cast<std::uint8_t>(i), 7, 200});
  }
  int parsed = 0, rejected = 0;
  for (int variant = 0; variant < 4; ++variant) {  // PLY ascii, PLY binary, PCD ascii, PCD binary
    const bool pcd = variant >= 2;
    const std::string path = (dir / (pcd ? "c.pcd" : "c.ply")).string();
    if (pcd) write_pcd(path, c, variant == 3);
    else write_ply(path, c, variant == 0 ? PlyFormat::kAscii : PlyFormat::kBinaryLittleEndian);
    const std::string good = slurp(path);
    auto parse = [&](const std::string& t) { return pcd ? parse_pcd(t) : parse_ply(t); };
    ASSERT_EQ(parse(good).xyz.size(), 20u);
    for (std::size_t n = 0; n < good.size(); ++n) {
      try {
        parse(good.substr(0, n));
        ++parsed;
      } catch (const Error&) {
        ++rejected;
      }
    }
    std::uint64_t s = 12345;
    for (int k = 0; k < 3000; ++k) {
      std::string bad = good;
      for (int j = 0; j < 1 + k % 4; ++j) {
        s = s * 6364136223846793005ull + 1442695040888963407ull;
        bad[static_cast<std::size_t>(s >> 33) % bad.size()] = static_cast<char>(s >> 17);
      }
      try {
        parse(bad);
        ++parsed;
      } catch (const Error&) {
        ++rejected;
      }
    }
  }
  std::printf("[ply-damage] %d damaged files parsed, %d rejected with semsafe::Error\n", parsed, rejected);
  EXPECT_GT(rejected, 2000);
  std::filesystem::remove_all(dir);
}
