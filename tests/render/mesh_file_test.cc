// Mesh targets: the loader against the procedural shapes it must reproduce (silhouette IoU),
// every file format the issue names, materials, and a clean one-line InputError for each kind
// of bad mesh.
#include "render/mesh_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <vector>

#include "core/error.h"
#include "cli_util.h"
#include "core/io.h"
#include "render/renderer.h"
#include "render_test_util.h"

namespace rcvs::render {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

fs::path TempDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("rcvs_mesh_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void Write(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

// An icosphere of unit radius: the icosahedron subdivided `levels` times, vertices on the sphere.
TriangleMesh Icosphere(int levels) {
  TriangleMesh m;
  m.name = "sphere";
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  for (const auto& v : std::vector<Eigen::Vector3f>{{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}})
    m.vertices_T.push_back(v.normalized());
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto midpoint = [&](std::uint32_t a, std::uint32_t b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.vertices_T.push_back((m.vertices_T[a] + m.vertices_T[b]).normalized());
      const auto id = static_cast<std::uint32_t>(m.vertices_T.size() - 1);
      mid.emplace(key, id);
      return id;
    };
    std::vector<std::array<std::uint32_t, 3>> next;
    for (const auto& tri : m.triangles) {
      const std::uint32_t a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      next.insert(next.end(), {{tri[0], a, c}, {tri[1], b, a}, {tri[2], c, b}, {a, b, c}});
    }
    m.triangles = std::move(next);
  }
  return m;
}

std::string AsciiStl(const TriangleMesh& m) {
  std::ostringstream os;
  os.precision(9);
  os << "solid sphere\n";
  for (const auto& t : m.triangles) {
    os << " facet normal 0 0 0\n  outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const auto& v = m.vertices_T[t[k]];
      os << "   vertex " << v.x() << " " << v.y() << " " << v.z() << "\n";
    }
    os << "  endloop\n endfacet\n";
  }
  os << "endsolid sphere\n";
  return os.str();
}

std::string AsciiPly(const TriangleMesh& m) {
  std::ostringstream os;
  os.precision(9);
  os << "ply\nformat ascii 1.0\nelement vertex " << m.vertices_T.size()
     << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << m.triangles.size()
     << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& v : m.vertices_T) os << v.x() << " " << v.y() << " " << v.z() << "\n";
  for (const auto& t : m.triangles) os << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  return os.str();
}

// A cube of side 2 as glTF 2.0 with an embedded (data URI) buffer: 8 float3 positions, 36 uint16 indices.
std::string CubeGltf() {
  std::string bin;
  auto put = [&](const void* p, size_t n) { bin.append(static_cast<const char*>(p), n); };
  for (int i = 0; i < 8; ++i) {
    const float v[3] = {(i & 1) ? 1.0f : -1.0f, (i & 2) ? 1.0f : -1.0f, (i & 4) ? 1.0f : -1.0f};
    put(v, sizeof v);
  }
  const std::uint16_t f[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : f) {
    const std::uint16_t idx[6] = {q[0], q[1], q[2], q[0], q[2], q[3]};
    put(idx, sizeof idx);
  }
  static const char* b64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string enc;
  for (size_t i = 0; i < bin.size(); i += 3) {
    std::uint32_t n = static_cast<unsigned char>(bin[i]) << 16;
    if (i + 1 < bin.size()) n |= static_cast<unsigned char>(bin[i + 1]) << 8;
    if (i + 2 < bin.size()) n |= static_cast<unsigned char>(bin[i + 2]);
    enc += b64[(n >> 18) & 63];
    enc += b64[(n >> 12) & 63];
    enc += i + 1 < bin.size() ? b64[(n >> 6) & 63] : '=';
    enc += i + 2 < bin.size() ? b64[n & 63] : '=';
  }
  return R"({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
  "meshes": [{"name": "cube", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1, "material": 0}]}],
  "materials": [{"name": "white", "pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.8, 0.7, 1.0]}}],
  "buffers": [{"byteLength": 168, "uri": "data:application/octet-stream;base64,)" +
         enc + R"("}],
  "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 96}, {"buffer": 0, "byteOffset": 96, "byteLength": 72}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3", "min": [-1, -1, -1], "max": [1, 1, 1]},
                {"bufferView": 1, "componentType": 5123, "count": 36, "type": "SCALAR"}]})";
}

size_t Triangles(const std::vector<TriangleMesh>& parts) {
  size_t n = 0;
  for (const auto& p : parts) n += p.triangles.size();
  return n;
}

// Pixels the target covers: noiseless, no Earth, the sun behind the camera so every visible
// surface is lit (no self-shadow in view).
std::vector<bool> Silhouette(const Scenario& s, RenderOptions o, const Vec3& r_BT_H) {
  o.draw_earth = false;
  o.sensor.noise = false;
  o.samples_per_pixel = 4;
  const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, 0.0);
  o.sunHat_N = dcm_HN.transpose() * (r_BT_H.normalized() + Vec3(0.0, 0.0, 0.05)).normalized();
  const Renderer r(s, o);
  const RenderPose pose{0.0, testing::LookAt(s, 0.0, -r_BT_H, Vec3(0.1, 0.2, 1.0)), r_BT_H};
  const Image img = r.Render(pose);
  std::vector<bool> mask(static_cast<size_t>(img.width) * img.height);
  for (int v = 0; v < img.height; ++v)
    for (int u = 0; u < img.width; ++u) mask[static_cast<size_t>(v) * img.width + u] = img.Gray(u, v) > 0.0;
  return mask;
}

double IoU(const std::vector<bool>& a, const std::vector<bool>& b) {
  size_t inter = 0, uni = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    inter += a[i] && b[i];
    uni += a[i] || b[i];
  }
  return uni == 0 ? 0.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

TEST(MeshFile, ExportedSatelliteRendersTheProceduralSilhouette) {
  const fs::path dir = TempDir("export");
  const auto parts = BuildSatellite();
  WriteObj(parts, dir / "satellite.obj");
  const auto loaded = LoadMeshFile((dir / "satellite.obj").string(), MeshPlacement{});
  ASSERT_EQ(loaded.size(), parts.size());
  for (size_t i = 0; i < parts.size(); ++i) {
    EXPECT_EQ(loaded[i].name, parts[i].name);
    EXPECT_EQ(loaded[i].material.albedo, parts[i].material.albedo) << parts[i].name;
    EXPECT_FLOAT_EQ(loaded[i].material.specular, parts[i].material.specular) << parts[i].name;
    EXPECT_FLOAT_EQ(loaded[i].material.shininess, parts[i].material.shininess) << parts[i].name;
  }
  EXPECT_EQ(Triangles(loaded), Triangles(parts));
  EXPECT_DOUBLE_EQ(BoundingRadius(loaded), SatelliteBoundingRadius());

  Scenario s = DefaultScenario();
  s.camera.width_px = s.camera.height_px = 128;
  RenderOptions mesh;
  mesh.target = TargetModel::kMesh;
  mesh.mesh_path = (dir / "satellite.obj").string();
  for (const Vec3& r_BT_H : {Vec3(3.0, -12.0, 2.0), Vec3(-8.0, 4.0, 6.0), Vec3(1.0, 2.0, -10.0)}) {
    const double iou = IoU(Silhouette(s, RenderOptions{}, r_BT_H), Silhouette(s, mesh, r_BT_H));
    std::printf("satellite OBJ vs procedural from (%g, %g, %g) m: IoU %.5f\n", r_BT_H.x(), r_BT_H.y(), r_BT_H.z(), iou);
    EXPECT_GE(iou, 0.99) << r_BT_H.transpose();
  }
}

// An icosphere (5120 triangles) in STL and PLY, scaled to 1.5 m, rotated and offset, against
// the analytic sphere of the same radius at the same place.
TEST(MeshFile, IcosphereFilesRenderTheAnalyticSphereSilhouette) {
  const fs::path dir = TempDir("sphere");
  const TriangleMesh sphere = Icosphere(4);
  Write(dir / "sphere.stl", AsciiStl(sphere));
  Write(dir / "sphere.ply", AsciiPly(sphere));
  const Scenario s = DefaultScenario();
  RenderOptions analytic;
  analytic.target = TargetModel::kSphere;
  analytic.sphere_radius_m = 1.5;
  const Vec3 r_BT_H(2.0, -9.0, 1.5);
  const auto reference = Silhouette(s, analytic, r_BT_H);
  for (const char* file : {"sphere.stl", "sphere.ply"}) {
    RenderOptions mesh;
    mesh.target = TargetModel::kMesh;
    mesh.mesh_path = (dir / file).string();
    mesh.mesh_placement.scale_m = 1.5;
    mesh.mesh_placement.dcm_TM = dynamics::MrpToDcm(Vec3(0.1, -0.2, 0.3));  // a sphere does not care
    const auto parts = LoadMeshFile(mesh.mesh_path, mesh.mesh_placement);
    EXPECT_EQ(Triangles(parts), 5120u) << file;
    EXPECT_NEAR(BoundingRadius(parts), 1.5, 1e-6) << file;
    const double iou = IoU(reference, Silhouette(s, mesh, r_BT_H));
    std::printf("%s (5120 triangles) vs analytic sphere: IoU %.5f\n", file, iou);
    EXPECT_GE(iou, 0.99) << file;
  }
}

TEST(MeshFile, PlacementScalesRotatesAndOffsets) {
  const fs::path dir = TempDir("placement");
  Write(dir / "tri.obj", "v 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n");
  MeshPlacement p;
  p.scale_m = 2.0;
  p.dcm_TM << 0, -1, 0, 1, 0, 0, 0, 0, 1;  // +90° about z
  p.r_MT_T = Vec3(0.5, 0.0, -1.0);
  const auto parts = LoadMeshFile((dir / "tri.obj").string(), p);
  ASSERT_EQ(parts.size(), 1u);
  ASSERT_EQ(parts[0].vertices_T.size(), 3u);
  EXPECT_TRUE(parts[0].vertices_T[0].isApprox(Eigen::Vector3f(0.5f, 2.0f, -1.0f)));
  EXPECT_TRUE(parts[0].vertices_T[1].isApprox(Eigen::Vector3f(-1.5f, 0.0f, -1.0f)));
  EXPECT_TRUE(parts[0].vertices_T[2].isApprox(Eigen::Vector3f(0.5f, 0.0f, 1.0f)));
  // No material in the file: the documented defaults.
  EXPECT_EQ(parts[0].material.specular, 0.0f);
  EXPECT_EQ(parts[0].material.emission, 0.0f);
}

TEST(MeshFile, ReadsGltfWithItsBaseColour) {
  const fs::path dir = TempDir("gltf");
  Write(dir / "cube.gltf", CubeGltf());
  const auto parts = LoadMeshFile((dir / "cube.gltf").string(), MeshPlacement{});
  ASSERT_EQ(parts.size(), 1u);
  EXPECT_EQ(parts[0].triangles.size(), 12u);
  EXPECT_NEAR(BoundingRadius(parts), std::sqrt(3.0), 1e-6);
  EXPECT_TRUE(parts[0].material.albedo.isApprox(Eigen::Vector3f(0.9f, 0.8f, 0.7f)));
}

TEST(MeshFile, DiffuseTextureSetsTheAlbedoAtTheHit) {
  const fs::path dir = TempDir("texture");
  // A 16 x 1 texture: red for s < ½, blue for s > ½.
  Image tex;
  tex.width = 16;
  tex.height = 1;
  for (int i = 0; i < 16; ++i) tex.data.insert(tex.data.end(), {static_cast<std::uint8_t>(i < 8 ? 255 : 0), 0,
                                                                  static_cast<std::uint8_t>(i < 8 ? 0 : 255)});
  WriteFileAtomic(dir / "rb.png", EncodePng(tex));
  Write(dir / "quad.mtl", "newmtl painted\nKd 1 1 1\nmap_Kd rb.png\n");
  // A 4 m square facing +x at x = 1 in T; s runs along −y (left to right in the image below).
  Write(dir / "quad.obj",
        "mtllib quad.mtl\nv 1 2 -2\nv 1 -2 -2\nv 1 -2 2\nv 1 2 2\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
        "usemtl painted\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n");
  const auto parts = LoadMeshFile((dir / "quad.obj").string(), MeshPlacement{});
  ASSERT_EQ(parts.size(), 1u);
  ASSERT_TRUE(parts[0].material.texture != nullptr);
  Scenario s = DefaultScenario();
  RenderOptions o;
  o.target = TargetModel::kMesh;
  o.mesh_path = (dir / "quad.obj").string();
  o.draw_earth = false;
  o.sensor.noise = false;
  const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, 0.0);
  o.sunHat_N = dcm_HN.transpose() * Vec3(1.0, 0.0, 0.0);  // target frame T = H (sigma_TH = 0)
  const Renderer r(s, o);
  const Vec3 r_BT_H(8.0, 0.0, 0.0);
  const Image img = r.Render({0.0, testing::LookAt(s, 0.0, -r_BT_H, Vec3(0, 0, 1)), r_BT_H});
  // Looking along −x_H with image up +z_H, image right (−y_B) is +y_H: s < ½ (y > 0) is on the right.
  const int v = img.height / 2, left = img.width / 2 - 10, right = img.width / 2 + 10;
  EXPECT_GT(img.at(right, v, 0), 200);
  EXPECT_LT(img.at(right, v, 2), 20);
  EXPECT_GT(img.at(left, v, 2), 200);
  EXPECT_LT(img.at(left, v, 0), 20);
}

// ---- bad meshes: one line naming the file and the problem, InputError (exit 2) ------------

std::string LoadError(const std::string& path) {
  try {
    LoadMeshFile(path, MeshPlacement{});
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);
    return e.what();
  }
  return "no error";
}

TEST(MeshFileErrors, MissingFile) {
  const std::string path = (TempDir("missing") / "nope.obj").string();
  EXPECT_EQ(LoadError(path), path + ": no such mesh file (target.mesh)");
}

TEST(MeshFileErrors, UnreadableFile) {
  const fs::path dir = TempDir("unreadable");
  Write(dir / "junk.glb", "this is not a binary glTF file at all");
  const std::string msg = LoadError((dir / "junk.glb").string());
  EXPECT_THAT(msg, HasSubstr((dir / "junk.glb").string() + ": cannot read the mesh file ("));
}

TEST(MeshFileErrors, FileWithoutTriangles) {
  const fs::path dir = TempDir("empty");
  Write(dir / "points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nl 2 3\n");
  const std::string msg = LoadError((dir / "points.obj").string());
  EXPECT_THAT(msg, HasSubstr((dir / "points.obj").string() + ": "));
  EXPECT_THAT(msg, ::testing::AnyOf(HasSubstr("has no triangles"), HasSubstr("cannot read the mesh file")));
}

// A corrupt binary STL (raw floats, one of them NaN) and an OBJ whose number overflows a float.
TEST(MeshFileErrors, NonFiniteVertex) {
  const fs::path dir = TempDir("nan");
  std::string stl(80, ' ');
  const std::uint32_t count = 1;
  stl.append(reinterpret_cast<const char*>(&count), 4);
  const float facet[12] = {0, 0, 1, 0, 0, 0, 1, std::nanf(""), 0, 0, 1, 0};  // normal, then 3 vertices
  stl.append(reinterpret_cast<const char*>(facet), sizeof facet);
  stl.append(2, '\0');
  Write(dir / "nan.stl", stl);
  EXPECT_THAT(LoadError((dir / "nan.stl").string()), HasSubstr((dir / "nan.stl").string() + ": vertex 1 of mesh '"));
  EXPECT_THAT(LoadError((dir / "nan.stl").string()), HasSubstr("' is not finite (1, nan, 0)"));
  Write(dir / "big.obj", "v 0 0 0\nv 1 1e39 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_EQ(LoadError((dir / "big.obj").string()),
            (dir / "big.obj").string() + ": vertex 1 of mesh 'defaultobject' is not finite (1, inf, 0)");
}

TEST(MeshFileErrors, UnreadableTexture) {
  const fs::path dir = TempDir("badtex");
  Write(dir / "m.mtl", "newmtl skin\nKd 1 1 1\nmap_Kd missing.png\n");
  Write(dir / "m.obj", "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3\n");
  EXPECT_EQ(LoadError((dir / "m.obj").string()),
            (dir / "m.obj").string() + ": material 'skin': diffuse texture 'missing.png' cannot be read (texture: cannot open '" +
                (dir / "missing.png").string() + "')");
}

TEST(MeshFileErrors, MeshLargerThanTheClosestRange) {
  const fs::path dir = TempDir("scale");
  WriteObj(BuildSatellite(), dir / "sat.obj");
  Scenario s = DefaultScenario();
  s.target.mesh = (dir / "sat.obj").string();
  s.target.mesh_scale_m = 1000.0;  // millimetres read as metres
  try {
    const Renderer r(s, RenderOptions::FromScenario(s, 1));
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr(s.target.mesh + ": the mesh's bounding radius "));
    EXPECT_THAT(std::string(e.what()), HasSubstr("m (target.mesh_scale_m = 1000) is not smaller than the closest range"));
  }
}

// ---- the CLI: `rcvs target` -------------------------------------------------------------

TEST(TargetCommand, ExportReproducesTheShippedExampleMesh) {
  const fs::path dir = TempDir("cli_export");
  const auto r = rcvs::testing::Rcvs("target --export " + (dir / "satellite.obj").string());
  ASSERT_EQ(r.status, 0) << r.out;
  const fs::path shipped = fs::path(RCVS_SOURCE_DIR) / "scenarios" / "meshes";
  EXPECT_EQ(ReadFile(dir / "satellite.obj", "export"), ReadFile(shipped / "satellite.obj", "shipped"));
  EXPECT_EQ(ReadFile(dir / "satellite.mtl", "export"), ReadFile(shipped / "satellite.mtl", "shipped"));
}

TEST(TargetCommand, BadMeshExitsTwoWithOneLine) {
  const fs::path dir = TempDir("cli_bad");
  Write(dir / "s.toml", "[target]\nmesh = \"nothing.obj\"\n");
  const auto r = rcvs::testing::Rcvs("target --scenario " + (dir / "s.toml").string());
  EXPECT_EQ(r.status, 2);
  // The scenario's loader names the missing mesh before the renderer would open it.
  EXPECT_EQ(r.out, "rcvs: error: " + (dir / "s.toml").string() + ": target.mesh: '" + (dir / "nothing.obj").string() +
                       "' is not a file (the path is relative to the scenario file)\n");
}

}  // namespace
}  // namespace rcvs::render
