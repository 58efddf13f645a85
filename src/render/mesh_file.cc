// The only file that includes assimp (STYLE: third-party headers stay in .cc files).
#include "render/mesh_file.h"

#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/error.h"
#include "core/io.h"
#include "dynamics/mrp.h"

namespace rcvs::render {

namespace fs = std::filesystem;

MeshPlacement MeshPlacement::FromConfig(const TargetConfig& target) {
  MeshPlacement p;
  p.scale_m = target.mesh_scale_m;
  p.dcm_TM = dynamics::MrpToDcm(target.mesh_sigma_TM);
  p.r_MT_T = target.mesh_r_MT_T_m;
  return p;
}

namespace {

// One line (assimp's messages may hold line breaks).
[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  std::string msg = path + ": " + what;
  std::replace_if(msg.begin(), msg.end(), [](char c) { return c == '\n' || c == '\r'; }, ' ');
  throw InputError(msg);
}

// Defaults where the file says nothing (docs/rendering.md § Mesh targets): mid-grey Lambertian,
// no specular lobe, no emission.
Material ReadMaterial(const aiScene& scene, const aiMaterial& am, const std::string& path, bool has_uv) {
  Material m;
  aiColor4D c;
  if (am.Get(AI_MATKEY_COLOR_DIFFUSE, c) == AI_SUCCESS || am.Get(AI_MATKEY_BASE_COLOR, c) == AI_SUCCESS) {
    m.albedo = Eigen::Vector3f(c.r, c.g, c.b).cwiseMax(0.0f).cwiseMin(1.0f);
  }
  float strength = 1.0f;
  am.Get(AI_MATKEY_SHININESS_STRENGTH, strength);
  if (am.Get(AI_MATKEY_COLOR_SPECULAR, c) == AI_SUCCESS) m.specular = std::max(0.0f, strength * (c.r + c.g + c.b) / 3.0f);
  float shininess = 0.0f;
  if (am.Get(AI_MATKEY_SHININESS, shininess) == AI_SUCCESS) m.shininess = std::max(1.0f, shininess);
  if (am.Get(AI_MATKEY_COLOR_EMISSIVE, c) == AI_SUCCESS) m.emission = std::max(0.0f, (c.r + c.g + c.b) / 3.0f);

  aiString tex;
  const bool has_tex = am.GetTexture(aiTextureType_DIFFUSE, 0, &tex) == AI_SUCCESS ||
                       am.GetTexture(aiTextureType_BASE_COLOR, 0, &tex) == AI_SUCCESS;
  if (!has_tex || !has_uv) return m;  // a texture without texture coordinates cannot be placed
  const std::string name = am.GetName().C_Str();
  const std::string where = "material '" + name + "': diffuse texture '" + tex.C_Str() + "'";
  if (const aiTexture* embedded = scene.GetEmbeddedTexture(tex.C_Str())) {
    if (embedded->mHeight != 0) Fail(path, where + " is an uncompressed embedded texture (only PNG/JPEG are read)");
    const std::string bytes(reinterpret_cast<const char*>(embedded->pcData), embedded->mWidth);
    try {
      m.texture = EarthTexture::FromImage(DecodeImage(bytes, tex.C_Str()));
    } catch (const InputError& e) {
      Fail(path, where + " cannot be read (" + e.what() + ")");
    }
    return m;
  }
  const fs::path tex_path = fs::path(path).parent_path() / tex.C_Str();
  try {
    m.texture = EarthTexture::Load(tex_path.string());
  } catch (const InputError& e) {
    Fail(path, where + " cannot be read (" + e.what() + ")");
  }
  return m;
}

}  // namespace

std::vector<TriangleMesh> LoadMeshFile(const std::string& path, const MeshPlacement& placement) {
  std::error_code ec;
  if (!fs::exists(path, ec)) Fail(path, "no such mesh file (target.mesh)");
  if (fs::is_directory(path, ec)) Fail(path, "is a directory, not a mesh file (target.mesh)");
  Assimp::Importer importer;
  // Node transforms are baked into the vertices (glTF scene graphs); polygons become triangles.
  // No aiProcess_JoinIdenticalVertices: it merges a NaN vertex into a finite one, hiding it.
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate | aiProcess_PreTransformVertices);
  if (scene == nullptr || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE)) {
    Fail(path, std::string("cannot read the mesh file (") + importer.GetErrorString() + ")");
  }
  std::vector<TriangleMesh> parts;
  const Eigen::Matrix3f dcm_TM = placement.dcm_TM.cast<float>();
  const Eigen::Vector3f r_MT_T = placement.r_MT_T.cast<float>();
  const auto scale = static_cast<float>(placement.scale_m);
  for (unsigned k = 0; k < scene->mNumMeshes; ++k) {
    const aiMesh& am = *scene->mMeshes[k];
    TriangleMesh part;
    part.name = am.mName.length > 0 ? am.mName.C_Str() : "mesh " + std::to_string(k);
    for (unsigned f = 0; f < am.mNumFaces; ++f) {
      const aiFace& face = am.mFaces[f];
      if (face.mNumIndices == 3) part.triangles.push_back({face.mIndices[0], face.mIndices[1], face.mIndices[2]});
    }
    if (part.triangles.empty()) continue;  // points or lines only
    part.vertices_T.reserve(am.mNumVertices);
    for (unsigned i = 0; i < am.mNumVertices; ++i) {
      const aiVector3D& v = am.mVertices[i];
      const Eigen::Vector3f p_M(v.x, v.y, v.z);
      if (!p_M.allFinite()) {
        Fail(path, "vertex " + std::to_string(i) + " of mesh '" + part.name + "' is not finite (" + FormatFull(v.x) +
                       ", " + FormatFull(v.y) + ", " + FormatFull(v.z) + ")");
      }
      part.vertices_T.push_back(dcm_TM * (scale * p_M) + r_MT_T);
    }
    const bool has_uv = am.HasTextureCoords(0);
    if (has_uv) {
      part.uv.reserve(am.mNumVertices);
      for (unsigned i = 0; i < am.mNumVertices; ++i) part.uv.emplace_back(am.mTextureCoords[0][i].x, am.mTextureCoords[0][i].y);
    }
    if (am.mMaterialIndex < scene->mNumMaterials) {
      part.material = ReadMaterial(*scene, *scene->mMaterials[am.mMaterialIndex], path, has_uv);
    }
    if (!part.material.texture) part.uv.clear();
    parts.push_back(std::move(part));
  }
  if (parts.empty()) Fail(path, "the mesh file has no triangles (target.mesh)");
  return parts;
}

double BoundingRadius(const std::vector<TriangleMesh>& parts) {
  double r = 0.0;
  for (const auto& m : parts)
    for (const auto& v : m.vertices_T) r = std::max(r, static_cast<double>(v.norm()));
  return r;
}

void WriteObj(const std::vector<TriangleMesh>& parts, const fs::path& obj_path) {
  const fs::path mtl_path = fs::path(obj_path).replace_extension(".mtl");
  // %.9g round-trips a float exactly, so the file is the same geometry as the parts.
  auto num = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.9g", v);
    return std::string(buf);
  };
  std::ostringstream obj, mtl;
  obj << "# RCVS target mesh: target body frame T, metres\nmtllib " << mtl_path.filename().string() << "\n";
  mtl << "# RCVS target materials: Lambert diffuse Kd, Blinn-Phong Ks and Ns, emission Ke\n";
  std::size_t base = 1;  // OBJ indices are 1-based and global
  for (const TriangleMesh& m : parts) {
    const Material& mat = m.material;
    mtl << "\nnewmtl " << m.name << "\nKd " << num(mat.albedo.x()) << " " << num(mat.albedo.y()) << " "
        << num(mat.albedo.z()) << "\nKs " << num(mat.specular) << " " << num(mat.specular) << " " << num(mat.specular)
        << "\nNs " << num(mat.shininess) << "\nKe " << num(mat.emission) << " " << num(mat.emission) << " "
        << num(mat.emission) << "\nillum 2\n";
    obj << "o " << m.name << "\nusemtl " << m.name << "\n";
    for (const auto& v : m.vertices_T) obj << "v " << num(v.x()) << " " << num(v.y()) << " " << num(v.z()) << "\n";
    for (const auto& t : m.triangles) obj << "f " << base + t[0] << " " << base + t[1] << " " << base + t[2] << "\n";
    base += m.vertices_T.size();
  }
  try {
    WriteFileAtomic(obj_path, obj.str());
    WriteFileAtomic(mtl_path, mtl.str());
  } catch (const std::exception& e) {
    throw RunError(std::string("WriteObj: ") + e.what());
  }
}

}  // namespace rcvs::render
