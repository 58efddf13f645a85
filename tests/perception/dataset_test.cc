// Dataset planning and rendering (docs/dataset.md): sizes, where the perturbations
// lie, label geometry, CSV round trip, determinism across thread counts, resumption.
#include "perception/dataset.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <set>

#include <unistd.h>

#include "core/error.h"
#include "core/io.h"
#include "core/stamp_cells.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "camera/camera.h"

namespace rcvs::perception {
namespace {

namespace fs = std::filesystem;

struct Fixture {
  Scenario s = DefaultScenario();
  guidance::NominalTrajectory nominal;
  Fixture() { nominal = guidance::SimulateNominal(s); }
};

const Fixture& F() {
  static const Fixture f;
  return f;
}

TEST(DatasetPlan, SizesFollowTheScenario) {
  const auto& f = F();
  const Dataset s0 = PlanDataset(f.s, f.nominal, Split::kS0);
  const Dataset s1 = PlanDataset(f.s, f.nominal, Split::kS1);
  const Dataset s2 = PlanDataset(f.s, f.nominal, Split::kS2);
  const auto& d = f.s.dataset;
  EXPECT_EQ(s0.samples.size(), static_cast<size_t>(d.s0_stamps * d.s0_per_stamp));
  EXPECT_EQ(s1.samples.size(), static_cast<size_t>(d.stamps * (d.s1_per_stamp + 1)));
  EXPECT_EQ(s2.samples.size(), static_cast<size_t>(d.stamps * d.s2_per_stamp));
  EXPECT_EQ(s0.stamp_times.size(), static_cast<size_t>(d.s0_stamps));
  EXPECT_DOUBLE_EQ(s1.stamp_times.front(), 0.0);
  EXPECT_DOUBLE_EQ(s1.stamp_times.back(), f.s.horizon.duration_s);
}

TEST(DatasetPlan, PerturbationsLieWhereTheSpecSays) {
  const auto& f = F();
  const double r = f.s.scaling.safe_set_radius;
  const Dataset s0 = PlanDataset(f.s, f.nominal, Split::kS0);
  const Dataset s1 = PlanDataset(f.s, f.nominal, Split::kS1);
  const Dataset s2 = PlanDataset(f.s, f.nominal, Split::kS2);
  double max0 = 0, max1 = 0, max2 = 0, mean1 = 0;
  for (size_t i = 0; i < s0.samples.size(); ++i) {
    const auto& smp = s0.samples[i];
    EXPECT_EQ(smp.on_nominal, i % f.s.dataset.s0_per_stamp == 0) << i;
    max0 = std::max(max0, smp.eta_scaled.norm());
  }
  for (size_t i = 0; i < s1.samples.size(); ++i) {
    const auto& smp = s1.samples[i];
    EXPECT_EQ(smp.on_nominal, i % (f.s.dataset.s1_per_stamp + 1) == 0) << i;
    EXPECT_EQ(smp.eta_scaled.tail<3>().norm(), 0.0) << "S1 deviations are attitude-only";
    max1 = std::max(max1, smp.eta_scaled.norm());
    if (!smp.on_nominal) mean1 += smp.eta_scaled.norm() / (s1.samples.size() - s1.stamp_times.size());
  }
  for (const auto& smp : s2.samples) max2 = std::max(max2, smp.eta_scaled.norm());
  EXPECT_LE(max0, f.s.dataset.s0_radius_factor * r);
  EXPECT_GT(max0, 0.95 * f.s.dataset.s0_radius_factor * r);  // the ball is filled (6-D: mass near the rim)
  EXPECT_LE(max1, r);
  EXPECT_GT(max1, 0.95 * r);
  EXPECT_LE(max2, r);
  EXPECT_GT(max2, 0.95 * r);
  // S1 and S2 radii uniform on [0, r]: E‖η̃‖ = r/2, and a quarter of the samples within r/4
  // (volume-uniform in 6-D would give 6/7 r and 0.02 %).
  double mean2 = 0, inner2 = 0;
  for (const auto& smp : s2.samples) {
    mean2 += smp.eta_scaled.norm() / s2.samples.size();
    inner2 += (smp.eta_scaled.norm() < 0.25 * r ? 1.0 : 0.0) / s2.samples.size();
  }
  EXPECT_NEAR(mean2, 0.5 * r, 0.03 * r);
  EXPECT_NEAR(mean1, 0.5 * r, 0.02 * r);
  EXPECT_NEAR(inner2, 0.25, 0.04);
}

TEST(DatasetPlan, StatesAndLabelsAreConsistent) {
  const auto& f = F();
  const guidance::NominalInterpolator interp(f.nominal, f.s.ego.inertia_kg_m2);
  const Dataset s2 = PlanDataset(f.s, f.nominal, Split::kS2);
  const camera::PinholeCamera cam = camera::PinholeCamera::FromConfig(f.s.camera);
  const Mat3 dcm_TH = dynamics::MrpToDcm(f.s.target.sigma_TH);
  for (size_t i = 0; i < s2.samples.size(); i += 37) {
    const auto& smp = s2.samples[i];
    // x = x̄ + D⁻¹ η̃ (scenario [scaling]).
    const Vec6 x_nom = interp.State(smp.t);
    EXPECT_NEAR(smp.sigma_BN[0], x_nom[0] + f.s.scaling.sigma_scale * smp.eta_scaled[0], 1e-15);
    EXPECT_NEAR(smp.omega_BN_B[2], x_nom[5] + f.s.scaling.omega_scale_rad_s * smp.eta_scaled[5], 1e-15);
    // r_TB_C: the target seen from the camera, range preserved.
    EXPECT_NEAR(smp.r_TB_C.norm(), smp.r_BT_H.norm(), 1e-12);
    const Mat3 dcm_HN = dynamics::CircularHillDcm(f.s.orbit, smp.t);
    const Mat3 dcm_BN = dynamics::MrpToDcm(smp.sigma_BN);
    const Vec3 r_TB_N = -(dcm_HN.transpose() * smp.r_BT_H);
    EXPECT_LT((dcm_BN.transpose() * smp.r_TB_C - r_TB_N).norm(), 1e-12);
    // σ_CT: C = B composed with the target's known attitude.
    const Mat3 dcm_CT = dynamics::MrpToDcm(smp.sigma_CT);
    EXPECT_LT((dcm_CT * dcm_TH * dcm_HN - dcm_BN).norm(), 1e-12);
    EXPECT_LE(smp.sigma_CT.norm(), 1.0);
    // The pixel centre is the pinhole projection; every sample keeps the target in view.
    const auto uv = cam.Project(smp.r_TB_C);
    ASSERT_TRUE(uv.has_value());
    EXPECT_DOUBLE_EQ(uv->x(), smp.u_px);
    EXPECT_DOUBLE_EQ(uv->y(), smp.v_px);
    EXPECT_TRUE(smp.in_view);
  }
  // After the slew the on-nominal images have the target centred (pointing error < 0.05°).
  const double f_px = cam.FocalPx();
  for (const auto& smp : s2.samples) {
    if (smp.t < 40.0 || smp.eta_scaled.norm() > 0) continue;
    EXPECT_NEAR(smp.u_px, 0.5 * f.s.camera.width_px, f_px * 0.05 * M_PI / 180);
  }
}

TEST(DatasetPlan, IsDeterministicAndSplitsAreIndependent) {
  const auto& f = F();
  const Dataset a = PlanDataset(f.s, f.nominal, Split::kS2);
  const Dataset b = PlanDataset(f.s, f.nominal, Split::kS2);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  for (size_t i = 0; i < a.samples.size(); ++i) {
    EXPECT_EQ(a.samples[i].eta_scaled, b.samples[i].eta_scaled);
    EXPECT_EQ(a.samples[i].noise_seed, b.samples[i].noise_seed);
  }
  // S1's deviations are not S2's, and every image has its own noise seed.
  const Dataset s1 = PlanDataset(f.s, f.nominal, Split::kS1);
  EXPECT_NE(s1.samples[1].eta_scaled.head<3>(), a.samples[1].eta_scaled.head<3>());
  std::set<std::uint64_t> seeds;
  for (const auto& smp : a.samples) seeds.insert(smp.noise_seed);
  for (const auto& smp : s1.samples) seeds.insert(smp.noise_seed);
  EXPECT_EQ(seeds.size(), a.samples.size() + s1.samples.size());
  // Another base seed gives other perturbations.
  Scenario other = f.s;
  other.seeds.base = 7;
  EXPECT_NE(PlanDataset(other, f.nominal, Split::kS2).samples[0].eta_scaled, a.samples[0].eta_scaled);
}

// labels.csv written and read back.
Dataset ThroughCsv(const Dataset& d) {
  std::ostringstream os;
  WriteCsv(os, DatasetToCsv(d));
  return DatasetFromCsv(ParseCsv(os.str(), "labels.csv"), d.split, "labels.csv");
}

// S2 draws each sample's time uniformly in its stamp's cell (core/stamp_cells.h), so that the
// calibration covers every time of the horizon (docs/theory.md § Calibrated error bound); S0 and
// S1 stay on their stamps.  Its η̃ is drawn before the time: the same η̃ as on the stamps.
TEST(DatasetPlan, S2TimesFillTheirStampsCellsAndS0S1SitOnTheStamps) {
  const auto& f = F();
  for (const Split split : {Split::kS0, Split::kS1}) {
    const Dataset d = PlanDataset(f.s, f.nominal, split);
    for (const auto& smp : d.samples) {
      ASSERT_EQ(smp.t, d.stamp_times[smp.stamp]) << SplitName(split) << " " << smp.index;
      ASSERT_EQ(smp.stamp_t, smp.t);
    }
  }
  const Dataset s2 = PlanDataset(f.s, f.nominal, Split::kS2);
  const double dt = s2.stamp_times[1] - s2.stamp_times[0];
  int interior = 0, lower_half = 0;
  double mean_offset = 0.0, max_offset = 0.0;
  for (const auto& smp : s2.samples) {
    const size_t k = static_cast<size_t>(smp.stamp);
    const TimeCell c = StampCell(s2.stamp_times, k);
    ASSERT_EQ(smp.stamp_t, s2.stamp_times[k]);
    ASSERT_GE(smp.t, c.lo) << smp.index;
    ASSERT_LE(smp.t, c.hi) << smp.index;
    ASSERT_GE(smp.t, 0.0);
    ASSERT_LE(smp.t, f.s.horizon.duration_s);
    if (k == 0 || k + 1 == s2.stamp_times.size()) continue;
    ++interior;
    const double u = (smp.t - smp.stamp_t) / dt;  // uniform on [−½, ½]
    lower_half += u < 0.0;
    mean_offset += u;
    max_offset = std::max(max_offset, std::abs(u));
  }
  mean_offset /= interior;
  // 980 interior samples: the mean of U(−½, ½) has standard deviation 0.0092, a half's count 15.7.
  EXPECT_NEAR(mean_offset, 0.0, 0.04);
  EXPECT_NEAR(lower_half, interior / 2, 4 * 15.7);
  EXPECT_GT(max_offset, 0.49);  // the cells are filled, not the stamps
  // The state is the nominal's at the sample's own time (StatesAndLabelsAreConsistent checks the
  // rest): x̄(t) differs from x̄(t_stamp) during the slew.
  const guidance::NominalInterpolator interp(f.nominal, f.s.ego.inertia_kg_m2);
  for (const auto& smp : s2.samples) {
    const Vec6 x_nom = interp.State(smp.t);
    ASSERT_NEAR(smp.sigma_BN[1], x_nom[1] + f.s.scaling.sigma_scale * smp.eta_scaled[1], 1e-15) << smp.index;
  }
}

// The labels carry the stamp's time beside the sample's: a stamp whose rows disagree on it, or a
// sample outside its stamp's cell (on its stamp in S0 and S1), is bad input naming the row.
TEST(DatasetCsv, ATimeOutsideItsStampsCellIsNamed) {
  const auto& f = F();
  const Dataset s2 = PlanDataset(f.s, f.nominal, Split::kS2);
  const Dataset back = ThroughCsv(s2);
  EXPECT_EQ(back.stamp_times, s2.stamp_times);
  for (size_t i = 0; i < s2.samples.size(); ++i) ASSERT_EQ(back.samples[i].t, s2.samples[i].t);
  auto expect_named = [](const CsvTable& t, Split split, const std::string& what) {
    try {
      DatasetFromCsv(t, split, "labels.csv");
      ADD_FAILURE() << "expected InputError: " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const int t_col = 3, stamp_t_col = 2;
  CsvTable t = DatasetToCsv(s2);
  ASSERT_EQ(t.header[t_col], "t_s");
  ASSERT_EQ(t.header[stamp_t_col], "stamp_t_s");
  t.rows[45][t_col] = s2.stamp_times[2] + 0.6 * (s2.stamp_times[1] - s2.stamp_times[0]);  // row 46: stamp 2
  expect_named(t, Split::kS2, "row 46: t_s");
  t = DatasetToCsv(s2);
  t.rows[41][stamp_t_col] += 1e-9;
  expect_named(t, Split::kS2, "row 42: stamp_t_s");
  const Dataset s1 = PlanDataset(f.s, f.nominal, Split::kS1);
  t = DatasetToCsv(s1);
  t.rows[5][t_col] += 1e-3;
  expect_named(t, Split::kS1, "row 6: t_s");
}

TEST(DatasetCsv, RoundTripsExactlyAndRejectsAMissingColumn) {
  const auto& f = F();
  const Dataset a = PlanDataset(f.s, f.nominal, Split::kS1);
  const Dataset b = ThroughCsv(a);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  EXPECT_EQ(a.stamp_times, b.stamp_times);
  for (size_t i = 0; i < a.samples.size(); ++i) {
    EXPECT_EQ(a.samples[i].eta_scaled, b.samples[i].eta_scaled);
    EXPECT_EQ(a.samples[i].sigma_CT, b.samples[i].sigma_CT);
    EXPECT_EQ(a.samples[i].r_TB_C, b.samples[i].r_TB_C);
    EXPECT_EQ(a.samples[i].noise_seed, b.samples[i].noise_seed);
    EXPECT_EQ(a.samples[i].on_nominal, b.samples[i].on_nominal);
  }
  CsvTable t = DatasetToCsv(a);
  t.header[26] = "u";
  try {
    DatasetFromCsv(t, Split::kS1, "labels.csv");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("u_px"), std::string::npos) << e.what();
  }
}

// A small scenario whose whole dataset renders in well under a second.
Scenario Small() {
  Scenario s = DefaultScenario();
  s.camera.width_px = s.camera.height_px = 32;
  s.render.samples_per_pixel = 1;
  s.dataset.s0_stamps = 3;
  s.dataset.s0_per_stamp = 4;
  s.dataset.stamps = 2;
  s.dataset.s1_per_stamp = 3;
  s.dataset.s2_per_stamp = 2;
  return s;
}

std::vector<Dataset> PlanAll(const Scenario& s, const guidance::NominalTrajectory& nominal) {
  return {PlanDataset(s, nominal, Split::kS0), PlanDataset(s, nominal, Split::kS1), PlanDataset(s, nominal, Split::kS2)};
}

TEST(DatasetRender, IsByteIdenticalWithOneAndTwoThreadsAndResumes) {
  const Scenario s = Small();
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const auto sets = PlanAll(s, nominal);
  const fs::path base = fs::temp_directory_path() / ("rcvs_dataset_test_" + std::to_string(::getpid()));
  fs::remove_all(base);
  const auto st1 = RenderDatasets(s, sets, base / "a", 1, true);
  const auto st2 = RenderDatasets(s, sets, base / "b", 2, true);
  const int total = 12 + 8 + 4;
  EXPECT_EQ(st1.rendered, total);
  EXPECT_EQ(st2.rendered, total);
  for (const auto& ds : sets) {
    for (const auto& smp : ds.samples) {
      const fs::path rel = SampleImagePath(ds.split, smp.index);
      EXPECT_EQ(ReadFile(base / "a" / rel, "a"), ReadFile(base / "b" / rel, "b")) << rel;
    }
    const std::string name(SplitName(ds.split));
    EXPECT_EQ(ReadFile(base / "a" / name / "labels.csv", "a"), ReadFile(base / "b" / name / "labels.csv", "b"));
  }
  // Images decode at the camera's size and the labels load back.
  const Dataset loaded = LoadDataset(base / "a", Split::kS1);
  EXPECT_EQ(loaded.samples.size(), sets[1].samples.size());
  const auto images = LoadDatasetImages(base / "a", loaded, s.camera, 2);
  ASSERT_EQ(images.size(), loaded.samples.size());
  EXPECT_EQ(images[0].width, 32);
  EXPECT_GT(images[0].MeanGray(), 0.0) << "the default sun lights the target";

  // Resume: only the missing images are rendered again, to the same bytes.
  const fs::path gone = base / "a" / SampleImagePath(Split::kS2, 1);
  const std::string before = ReadFile(gone, "gone");
  fs::remove(gone);
  fs::remove(base / "a" / SampleImagePath(Split::kS0, 5));
  const auto st3 = RenderDatasets(s, sets, base / "a", 2, true);
  EXPECT_EQ(st3.rendered, 2);
  EXPECT_EQ(st3.reused, total - 2);
  EXPECT_EQ(ReadFile(gone, "gone"), before);

  // Another plan (other seed) starts afresh: no stale image survives.
  Scenario other = s;
  other.seeds.base = 9;
  other.dataset.s2_per_stamp = 1;
  const auto sets2 = PlanAll(other, nominal);
  const auto st4 = RenderDatasets(other, sets2, base / "a", 2, true);
  EXPECT_EQ(st4.reused, 0);
  EXPECT_FALSE(fs::exists(base / "a" / SampleImagePath(Split::kS2, 3)));
  EXPECT_NE(ReadFile(base / "a" / SampleImagePath(Split::kS2, 1), "new"), before);

  // A missing image is a clear error when loading.
  fs::remove(base / "a" / SampleImagePath(Split::kS2, 0));
  EXPECT_THROW(LoadDatasetImages(base / "a", sets2[2], s.camera, 1), InputError);
  fs::remove_all(base);
}

}  // namespace
}  // namespace rcvs::perception
