#include "perception/dataset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/log.h"
#include "core/parallel.h"
#include "core/seeds.h"
#include "core/stage_runner.h"
#include "core/stamp_cells.h"
#include "dynamics/hcw.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "camera/camera.h"
#include "render/renderer.h"
#include "render/sensor.h"

namespace rcvs::perception {

namespace fs = std::filesystem;

std::string_view SplitName(Split split) {
  switch (split) {
    case Split::kS0:
      return "S0";
    case Split::kS1:
      return "S1";
    case Split::kS2:
      return "S2";
  }
  return "?";
}

fs::path SampleImagePath(Split split, int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "%06d.png", index);
  return fs::path(std::string(SplitName(split))) / name;
}

namespace {

// Counter-based random stream (the sensor's hash): every draw is a pure function of
// (seed, split, sample, draw), so a plan never depends on the order in which it is built.
struct Stream {
  std::uint64_t seed;
  std::uint64_t counter;
  std::uint64_t draw = 0;
  double Uniform() { return render::HashUniform(seed, counter, draw++); }
  double Gaussian() {  // Box–Muller
    const double u1 = Uniform(), u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
};

/// Uniform in the d-dimensional ball of radius R (direction from a Gaussian, radius R u^{1/d}).
template <int d>
Eigen::Matrix<double, d, 1> UniformInBall(Stream* rng, double R) {
  Eigen::Matrix<double, d, 1> g;
  do {
    for (int i = 0; i < d; ++i) g[i] = rng->Gaussian();
  } while (g.norm() < 1e-12);
  return g.normalized() * (R * std::pow(rng->Uniform(), 1.0 / d));
}

std::vector<double> EvenGrid(double T, int n) {
  std::vector<double> t(n);
  for (int k = 0; k < n; ++k) t[k] = n == 1 ? 0.0 : T * k / (n - 1);
  return t;
}

constexpr std::uint64_t kSeedMask = (std::uint64_t{1} << 53) - 1;  // exact in a CSV double

}  // namespace

Dataset PlanDataset(const Scenario& s, const guidance::NominalTrajectory& nominal, Split split) {
  if (nominal.samples.size() < 2) throw InputError("nominal.csv: fewer than two samples, cannot plan the dataset");
  const double T = s.horizon.duration_s;
  if (nominal.samples.front().t > 1e-9 || nominal.samples.back().t < T - 1e-9) {
    throw InputError("nominal.csv: covers [" + FormatFull(nominal.samples.front().t) + ", " +
                     FormatFull(nominal.samples.back().t) + "] s, not the horizon [0, " + FormatFull(T) + "] s");
  }
  const guidance::NominalInterpolator interp(nominal, s.ego.inertia_kg_m2);
  const dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(s);
  const camera::PinholeCamera camera = camera::PinholeCamera::FromConfig(s.camera);
  const Mat3 dcm_TH = dynamics::MrpToDcm(s.target.sigma_TH);
  const double r = s.scaling.safe_set_radius;
  Vec6 Dinv;
  Dinv << Vec3::Constant(s.scaling.sigma_scale), Vec3::Constant(s.scaling.omega_scale_rad_s);

  const DatasetConfig& dc = s.dataset;
  Dataset ds;
  ds.split = split;
  int per_stamp = 0;
  switch (split) {
    case Split::kS0:
      ds.stamp_times = EvenGrid(T, dc.s0_stamps);
      per_stamp = dc.s0_per_stamp;
      break;
    case Split::kS1:
      ds.stamp_times = EvenGrid(T, dc.stamps);
      per_stamp = dc.s1_per_stamp + 1;
      break;
    case Split::kS2:
      ds.stamp_times = EvenGrid(T, dc.stamps);
      per_stamp = dc.s2_per_stamp;
      break;
  }
  const std::uint64_t base = StageSeed(s.seeds.base, "dataset");
  const std::uint64_t split_seed = HashCounter(base, 0x5EED0000u + static_cast<std::uint64_t>(split), 0);
  ds.samples.reserve(ds.stamp_times.size() * per_stamp);
  for (size_t k = 0; k < ds.stamp_times.size(); ++k) {
    const TimeCell cell = StampCell(ds.stamp_times, k);
    for (int j = 0; j < per_stamp; ++j) {
      DatasetSample smp;
      smp.index = static_cast<int>(ds.samples.size());
      smp.stamp = static_cast<int>(k);
      smp.stamp_t = ds.stamp_times[k];
      Stream rng{split_seed, static_cast<std::uint64_t>(smp.index)};
      Vec6 eta = Vec6::Zero();
      if (split == Split::kS2) {
        // Uniform direction, radius uniform on [0, r] (docs/dataset.md: volume-uniform sampling of
        // the 6-D ball puts 98 % of the samples beyond r/2; closed-loop states live near the nominal).
        eta = UniformInBall<6>(&rng, 1.0).normalized() * (r * rng.Uniform());
      } else if (j > 0 && split == Split::kS0) {
        eta = UniformInBall<6>(&rng, dc.s0_radius_factor * r);
      } else if (j > 0 && split == Split::kS1) {
        // Attitude-only, uniform direction, ‖δσ̃‖ uniform on [0, r]: the envelope fit needs every
        // radius; the Lipschitz construction uses only the shell [r/2, r] (docs/dataset.md).
        eta.head<3>() = UniformInBall<3>(&rng, 1.0).normalized() * (r * rng.Uniform());
      }
      // S2's time uniform in its stamp's cell (core/stamp_cells.h), drawn after η so that η is
      // the draw it was when S2 sat on the stamps: the calibration then covers every time of the
      // horizon (docs/theory.md § Calibrated error bound).  S0 and S1 stay on their stamps.
      const double t = split == Split::kS2 ? cell.lo + (cell.hi - cell.lo) * rng.Uniform() : smp.stamp_t;
      smp.t = t;
      const Vec6 x_nom = interp.State(t);
      const Vec3 r_BT_H = orbit.Position(t);
      const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, t);
      const Mat3 dcm_TN = dcm_TH * dcm_HN;
      smp.on_nominal = eta.isZero(0.0);
      smp.eta_scaled = eta;
      const Vec6 x = x_nom + Dinv.cwiseProduct(eta);
      smp.sigma_BN = x.head<3>();
      smp.omega_BN_B = x.tail<3>();
      smp.r_BT_H = r_BT_H;
      const Mat3 dcm_BN = dynamics::MrpToDcm(smp.sigma_BN);
      smp.r_TB_C = dcm_BN * dcm_HN.transpose() * (-r_BT_H);
      smp.sigma_CT = dynamics::MrpToShortSet(dynamics::DcmToMrp(dcm_BN * dcm_TN.transpose()));
      if (auto uv = camera.Project(smp.r_TB_C)) {
        smp.u_px = uv->x();
        smp.v_px = uv->y();
        smp.in_view = camera.InImage(*uv);
      } else {
        smp.u_px = smp.v_px = std::nan("");
      }
      smp.noise_seed = (HashCounter(split_seed, static_cast<std::uint64_t>(smp.index), 0xC0FFEE) & kSeedMask) | 1u;
      ds.samples.push_back(smp);
    }
  }
  return ds;
}

namespace {
const std::vector<std::string>& Columns() {
  static const std::vector<std::string> cols = {
      "index",      "stamp",      "stamp_t_s",  "t_s",        "on_nominal", "eta_0",      "eta_1",      "eta_2",      "eta_3",
      "eta_4",      "eta_5",      "sigma_BN_1", "sigma_BN_2", "sigma_BN_3", "omega_BN_B_1", "omega_BN_B_2",
      "omega_BN_B_3", "r_BT_H_x", "r_BT_H_y",   "r_BT_H_z",   "r_TB_C_x",   "r_TB_C_y",   "r_TB_C_z",   "sigma_CT_1",
      "sigma_CT_2", "sigma_CT_3", "u_px",       "v_px",       "in_view",    "noise_seed"};
  return cols;
}
}  // namespace

CsvTable DatasetToCsv(const Dataset& ds) {
  CsvTable table;
  table.header = Columns();
  table.rows.reserve(ds.samples.size());
  for (const auto& smp : ds.samples) {
    std::vector<double> row = {static_cast<double>(smp.index), static_cast<double>(smp.stamp), smp.stamp_t, smp.t,
                               smp.on_nominal ? 1.0 : 0.0};
    for (int i = 0; i < 6; ++i) row.push_back(smp.eta_scaled[i]);
    for (const Vec3* v : {&smp.sigma_BN, &smp.omega_BN_B, &smp.r_BT_H, &smp.r_TB_C, &smp.sigma_CT})
      for (int i = 0; i < 3; ++i) row.push_back((*v)[i]);
    row.push_back(smp.u_px);
    row.push_back(smp.v_px);
    row.push_back(smp.in_view ? 1.0 : 0.0);
    row.push_back(static_cast<double>(smp.noise_seed));
    table.rows.push_back(std::move(row));
  }
  return table;
}

Dataset DatasetFromCsv(const CsvTable& table, Split split, const std::string& source) {
  std::vector<int> col;
  for (const auto& name : Columns()) col.push_back(table.Column(name, source));
  Dataset ds;
  ds.split = split;
  for (size_t i = 0; i < table.rows.size(); ++i) {
    const auto& row = table.rows[i];
    auto get = [&](int c) { return row[col[c]]; };
    DatasetSample smp;
    smp.index = static_cast<int>(get(0));
    if (smp.index != static_cast<int>(i)) {
      throw InputError(source + ": row " + std::to_string(i + 1) + " has index " + FormatFull(get(0)) +
                       " (indices must be 0, 1, 2, ... in order)");
    }
    smp.stamp = static_cast<int>(get(1));
    smp.stamp_t = get(2);
    smp.t = get(3);
    smp.on_nominal = get(4) != 0.0;
    for (int k = 0; k < 6; ++k) smp.eta_scaled[k] = get(5 + k);
    Vec3* vs[] = {&smp.sigma_BN, &smp.omega_BN_B, &smp.r_BT_H, &smp.r_TB_C, &smp.sigma_CT};
    for (int v = 0; v < 5; ++v)
      for (int k = 0; k < 3; ++k) (*vs[v])[k] = get(11 + 3 * v + k);
    smp.u_px = get(26);
    smp.v_px = get(27);
    smp.in_view = get(28) != 0.0;
    smp.noise_seed = static_cast<std::uint64_t>(get(29));
    if (smp.stamp < 0 || !std::isfinite(smp.t) || !std::isfinite(smp.stamp_t)) {
      throw InputError(source + ": row " + std::to_string(i + 1) + ": stamp must be >= 0, stamp_t_s and t_s finite");
    }
    if (ds.stamp_times.size() <= static_cast<size_t>(smp.stamp)) ds.stamp_times.resize(smp.stamp + 1, std::nan(""));
    double& stamp_t = ds.stamp_times[smp.stamp];
    if (!std::isnan(stamp_t) && stamp_t != smp.stamp_t) {
      throw InputError(source + ": row " + std::to_string(i + 1) + ": stamp_t_s " + FormatFull(smp.stamp_t) + " of stamp " +
                       std::to_string(smp.stamp) + " differs from its earlier rows' " + FormatFull(stamp_t));
    }
    stamp_t = smp.stamp_t;
    ds.samples.push_back(smp);
  }
  for (size_t k = 0; k < ds.stamp_times.size(); ++k) {
    if (std::isnan(ds.stamp_times[k])) throw InputError(source + ": stamp " + std::to_string(k) + " has no sample");
    if (k > 0 && !(ds.stamp_times[k] > ds.stamp_times[k - 1]))
      throw InputError(source + ": stamp_t_s of stamp " + std::to_string(k) + " is not after stamp " + std::to_string(k - 1) + "'s");
  }
  // Each sample's time in its stamp's cell (core/stamp_cells.h), on the stamp itself in S0 and S1.
  for (size_t i = 0; i < ds.samples.size(); ++i) {
    const DatasetSample& smp = ds.samples[i];
    const TimeCell cell = StampCell(ds.stamp_times, static_cast<size_t>(smp.stamp));
    const bool ok = split == Split::kS2 ? smp.t >= cell.lo && smp.t <= cell.hi : smp.t == smp.stamp_t;
    if (!ok) {
      throw InputError(source + ": row " + std::to_string(i + 1) + ": t_s " + FormatFull(smp.t) + " is " +
                       (split == Split::kS2 ? "outside its stamp's cell [" + FormatFull(cell.lo) + ", " + FormatFull(cell.hi) + "] s"
                                            : "not its stamp_t_s " + FormatFull(smp.stamp_t)));
    }
  }
  return ds;
}

DatasetRenderStats RenderDatasets(const Scenario& s, const std::vector<Dataset>& datasets, const fs::path& root,
                                  int threads, bool quiet) {
  Stopwatch clock;
  DatasetRenderStats stats;
  // One image per worker at a time (Embree traversal and shading run on the worker's thread):
  // near-linear scaling without any per-image synchronisation; the noise seed is per image.
  const render::RenderOptions opt = render::RenderOptions::FromScenario(s, 1);
  if (auto err = opt.Validate()) throw InputError("render: " + *err);
  const render::Renderer renderer(s, opt);

  struct Job {
    const Dataset* ds;
    int index;
  };
  std::vector<Job> jobs;
  for (const Dataset& ds : datasets) {
    const fs::path dir = root / std::string(SplitName(ds.split));
    fs::create_directories(dir);
    // The plan hash covers every label and the [render] section: images of another plan are stale.
    std::ostringstream plan;
    WriteCsv(plan, DatasetToCsv(ds));
    plan << SectionToToml(s, "render") << SectionToToml(s, "camera") << SectionToToml(s, "target")
         << SectionToToml(s, "orbit");
    if (!s.target.mesh.empty()) plan << "mesh " << HashFile(s.target.mesh) << "\n";
    const std::string hash = HashHex(plan.str());
    const fs::path hash_file = dir / "plan.hash";
    std::error_code ec;
    const bool same_plan = fs::exists(hash_file, ec) && ReadFile(hash_file, "plan.hash") == hash;
    if (!same_plan) {
      for (const auto& entry : fs::directory_iterator(dir)) fs::remove_all(entry.path());
      WriteFileAtomic(hash_file, hash);
    }
    for (const DatasetSample& smp : ds.samples) {
      if (same_plan && fs::exists(root / SampleImagePath(ds.split, smp.index), ec)) {
        ++stats.reused;
      } else {
        jobs.push_back({&ds, smp.index});
      }
    }
  }

  {
    Progress progress("dataset", static_cast<std::int64_t>(jobs.size()));
    try {
      ParallelFor(
          static_cast<int>(jobs.size()), threads,
          [&](int j) {
            const DatasetSample& smp = jobs[j].ds->samples[jobs[j].index];
            render::RenderPose pose;
            pose.t = smp.t;
            pose.sigma_BN = smp.sigma_BN;
            pose.r_BT_H = smp.r_BT_H;
            pose.noise_seed = smp.noise_seed;
            pose.omega_BN_B = smp.omega_BN_B;  // motion blur (render.exposure_time_s)
            WriteFileAtomic(root / SampleImagePath(jobs[j].ds->split, smp.index), render::EncodePng(renderer.Render(pose)));
          },
          [&](int done) {
            if (!quiet) progress.Update(done);
          });
    } catch (const std::exception& e) {
      throw RunError(std::string("dataset: rendering failed: ") + e.what());
    }
    if (!quiet) progress.Finish();
  }
  // labels.csv last: its presence (with the stage stamp) marks a complete split.
  for (const Dataset& ds : datasets) {
    const fs::path dir = root / std::string(SplitName(ds.split));
    const CsvTable table = DatasetToCsv(ds);
    WriteFileAtomic(dir / "labels.csv", [&](std::ostream& os) { WriteCsv(os, table); });
  }
  stats.rendered = static_cast<int>(jobs.size());
  stats.seconds = clock.Seconds();
  return stats;
}

Dataset LoadDataset(const fs::path& root, Split split) {
  const fs::path csv = root / std::string(SplitName(split)) / "labels.csv";
  return DatasetFromCsv(ParseCsv(ReadFile(csv, "labels.csv"), csv.string()), split, csv.string());
}

std::vector<render::Image> LoadDatasetImages(const fs::path& root, const Dataset& ds, const CameraConfig& camera,
                                             int threads) {
  std::vector<render::Image> images(ds.samples.size());
  // An unreadable or wrongly sized image is bad input: the first one's InputError is rethrown.
  ParallelFor(static_cast<int>(images.size()), threads, [&](int i) {
    const fs::path path = root / SampleImagePath(ds.split, ds.samples[i].index);
    images[i] = render::DecodeImage(ReadFile(path, "dataset image"), path.string());
    if (images[i].width != camera.width_px || images[i].height != camera.height_px) {
      throw InputError(path.string() + ": image is " + std::to_string(images[i].width) + "x" +
                       std::to_string(images[i].height) + ", the scenario's camera is " +
                       std::to_string(camera.width_px) + "x" + std::to_string(camera.height_px));
    }
  });
  return images;
}

}  // namespace rcvs::perception
