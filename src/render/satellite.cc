#include "render/satellite.h"

#include <cmath>

namespace rcvs::render {

namespace {
using V = Eigen::Vector3f;

void AddBox(TriangleMesh* m, const V& lo, const V& hi) {
  const auto base = static_cast<std::uint32_t>(m->vertices_T.size());
  for (int i = 0; i < 8; ++i) {
    m->vertices_T.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
  }
  // Faces (outward CCW): −x, +x, −y, +y, −z, +z.
  const std::uint32_t f[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
  for (const auto& q : f) {
    m->triangles.push_back({base + q[0], base + q[1], base + q[2]});
    m->triangles.push_back({base + q[0], base + q[2], base + q[3]});
  }
}

/// Paraboloid z = z0 + depth (r/R)², opening towards +z, centred at (cx, cy).
void AddDish(TriangleMesh* m, float cx, float cy, float z0, float radius, float depth, int rings, int sectors) {
  const auto base = static_cast<std::uint32_t>(m->vertices_T.size());
  m->vertices_T.emplace_back(cx, cy, z0);
  for (int r = 1; r <= rings; ++r) {
    const float rr = radius * r / rings;
    for (int s = 0; s < sectors; ++s) {
      const float a = 2.0f * static_cast<float>(M_PI) * s / sectors;
      m->vertices_T.emplace_back(cx + rr * std::cos(a), cy + rr * std::sin(a), z0 + depth * (rr / radius) * (rr / radius));
    }
  }
  auto idx = [&](int r, int s) { return r == 0 ? base : base + 1 + (r - 1) * sectors + (s % sectors); };
  for (int s = 0; s < sectors; ++s) m->triangles.push_back({idx(0, 0), idx(1, s), idx(1, s + 1)});
  for (int r = 1; r < rings; ++r) {
    for (int s = 0; s < sectors; ++s) {
      m->triangles.push_back({idx(r, s), idx(r + 1, s), idx(r + 1, s + 1)});
      m->triangles.push_back({idx(r, s), idx(r + 1, s + 1), idx(r, s + 1)});
    }
  }
}

/// Nozzle cone: apex on the face at x = x0, base circle (radius r) at x = x0 − length.
void AddNozzle(TriangleMesh* m, float x0, float cy, float cz, float radius, float length, int sectors) {
  const auto base = static_cast<std::uint32_t>(m->vertices_T.size());
  m->vertices_T.emplace_back(x0, cy, cz);  // apex on the face
  for (int s = 0; s < sectors; ++s) {
    const float a = 2.0f * static_cast<float>(M_PI) * s / sectors;
    m->vertices_T.emplace_back(x0 - length, cy + radius * std::cos(a), cz + radius * std::sin(a));
  }
  for (int s = 0; s < sectors; ++s) {
    m->triangles.push_back({base, base + 1 + static_cast<std::uint32_t>(s),
                            base + 1 + static_cast<std::uint32_t>((s + 1) % sectors)});
  }
}

Material Diffuse(float r, float g, float b) {
  Material mat;
  mat.albedo = V(r, g, b);
  return mat;
}
}  // namespace

std::vector<TriangleMesh> BuildSatellite(const SatelliteMaterials& materials) {
  std::vector<TriangleMesh> parts;

  TriangleMesh bus{"bus", {}, {}, Diffuse(0.0f, 0.0f, 0.0f), {}};  // gold MLI foil
  bus.material.albedo = materials.foil_albedo;
  AddBox(&bus, V(-0.75f, -0.5f, -0.5f), V(0.75f, 0.5f, 0.5f));
  parts.push_back(std::move(bus));

  // Wings along ±z_T (the orbit normal when sigma_TH = 0), cells facing ±y_T (two-sided).
  TriangleMesh cells{"solar_cells", {}, {}, Diffuse(0.04f, 0.06f, 0.18f), {}};
  cells.material.specular = materials.cell_specular;
  cells.material.shininess = materials.cell_shininess;
  const float w = 0.8f, l = 0.6f, gap = 0.05f, t = 0.03f, z0 = 0.75f;
  for (int side : {+1, -1}) {
    const int panels = side > 0 ? 3 : 2;
    for (int p = 0; p < panels; ++p) {
      const float a = z0 + p * (l + gap), b = a + l;
      const float lo = side > 0 ? a : -b, hi = side > 0 ? b : -a;
      AddBox(&cells, V(-0.5f * w, -0.5f * t, lo), V(0.5f * w, 0.5f * t, hi));
    }
  }
  parts.push_back(std::move(cells));

  TriangleMesh booms{"booms", {}, {}, Diffuse(0.5f, 0.5f, 0.5f), {}};
  AddBox(&booms, V(-0.03f, -0.03f, 0.5f), V(0.03f, 0.03f, z0));
  AddBox(&booms, V(-0.03f, -0.03f, -z0), V(0.03f, 0.03f, -0.5f));
  AddBox(&booms, V(-1.0f, 0.22f, -0.03f), V(-0.75f, 0.28f, 0.03f));  // dish mast on the −x face
  parts.push_back(std::move(booms));

  // Dish built opening towards +z, then turned to open towards −x_T (nadir): (x, y, z) → (−z, y, x).
  TriangleMesh dish{"dish", {}, {}, Diffuse(0.85f, 0.85f, 0.85f), {}};
  AddDish(&dish, 0.0f, 0.25f, 1.0f, 0.45f, 0.15f, 6, 24);
  for (auto& v : dish.vertices_T) v = V(-v.z(), v.y(), v.x());
  for (auto& tri : dish.triangles) std::swap(tri[1], tri[2]);
  parts.push_back(std::move(dish));

  TriangleMesh features{"features", {}, {}, Diffuse(0.3f, 0.3f, 0.32f), {}};
  AddBox(&features, V(0.4f, 0.5f, 0.2f), V(0.7f, 0.75f, 0.45f));   // star tracker, +y face, (+x, +z) corner
  AddNozzle(&features, 0.75f, -0.25f, -0.2f, 0.15f, -0.3f, 16);     // thruster, +x face, offset (−y, −z)
  parts.push_back(std::move(features));

  TriangleMesh payload{"payload", {}, {}, Diffuse(0.9f, 0.9f, 0.9f), {}};
  AddBox(&payload, V(0.75f, 0.05f, 0.1f), V(0.95f, 0.4f, 0.4f));    // +x face, (+y, +z) quadrant
  parts.push_back(std::move(payload));
  return parts;
}

SatelliteMaterials SatelliteMaterials::FromConfig(const RenderConfig& rc) {
  return {.foil_albedo = rc.foil_albedo.cast<float>(),
          .cell_specular = static_cast<float>(rc.cell_specular),
          .cell_shininess = static_cast<float>(rc.cell_shininess)};
}

double SatelliteBoundingRadius() {
  double r = 0.0;
  for (const auto& m : BuildSatellite())
    for (const auto& v : m.vertices_T) r = std::max(r, static_cast<double>(v.norm()));
  return r;
}

}  // namespace rcvs::render
