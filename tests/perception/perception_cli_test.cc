// nominal → dataset → train → errmodel through the real binary on a tiny scenario: the artifacts,
// the stage cache, clear errors for a model of the wrong size, and the composed map recovering
// known states from freshly rendered images within the error model it produced.
#include <filesystem>
#include <fstream>
#include <string>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "cli_util.h"
#include "core/io.h"
#include "core/scenario.h"
#include "guidance/nominal.h"
#include "perception/perception_map.h"
#include "perception/pose_net.h"
#include "render/renderer.h"

namespace {

namespace fs = std::filesystem;

using rcvs::testing::CmdResult;
using rcvs::testing::Rcvs;

const char* kTiny = R"([camera]
width_px = 64
height_px = 64
[render]
samples_per_pixel = 1
[dataset]
s0_stamps = 20
s0_per_stamp = 8
stamps = 3
s1_per_stamp = 40
s2_per_stamp = 4
[train]
epochs = 4
batch = 16
[errmodel]
min_coverage = 0.0
# a handful of S2 samples: the calibration needs (1 - alpha)^n <= delta (docs/errormodel.md § Calibration)
alpha = 0.9
)";

TEST(PerceptionCli, DatasetTrainErrmodelWriteTheirArtifactsAndCache) {
  const fs::path d = fs::temp_directory_path() / ("rcvs_perception_cli_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::ofstream(d / "tiny.toml") << kTiny;
  const std::string args = " --scenario " + (d / "tiny.toml").string() + " --out " + (d / "run").string();
  ASSERT_EQ(Rcvs("nominal" + args).status, 0);
  const CmdResult ds = Rcvs("dataset" + args);
  ASSERT_EQ(ds.status, 0) << ds.out;
  EXPECT_NE(ds.out.find(" 123 images at 3 stamps"), std::string::npos) << ds.out;
  for (const char* split : {"S0", "S1", "S2"}) EXPECT_TRUE(fs::exists(d / "run" / "dataset" / split / "labels.csv"));
  EXPECT_TRUE(fs::exists(d / "run" / "dataset" / "S0" / "000159.png"));

  const CmdResult tr = Rcvs("train" + args);
  ASSERT_EQ(tr.status, 0) << tr.out;
  EXPECT_TRUE(fs::exists(d / "run" / "model.rcvsnet"));
  const rcvs::CsvTable curve = rcvs::ParseCsv(rcvs::ReadFile(d / "run" / "training_curve.csv", "curve"), "curve");
  ASSERT_GE(curve.rows.size(), 2u);
  const int loss = curve.Column("train_loss");
  EXPECT_LT(curve.rows.back()[loss], curve.rows.front()[loss]) << "training reduces the loss";

  const CmdResult em = Rcvs("errmodel" + args);
  ASSERT_EQ(em.status, 0) << em.out;
  std::ifstream in(d / "run" / "error_model.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["format"], "rcvs.error_model/1");
  EXPECT_EQ(j["stamps"].size(), 3u);
  EXPECT_EQ(j["coverage"]["samples"].get<int>(), 12);
  EXPECT_EQ(j["perception"]["s2_samples"].get<int>(), 12);
  EXPECT_GT(j["perception"]["attitude_error_deg"]["max"].get<double>(), 0.0);
  EXPECT_EQ(j["method"], "envelope");
  EXPECT_EQ(j["alternative"]["method"], "lipschitz");
  // Every sample with its bound; the envelope (safety >= 1) covers every S1 sample it was fitted to.
  const rcvs::CsvTable es = rcvs::ParseCsv(rcvs::ReadFile(d / "run" / "error_samples.csv", "es"), "es");
  ASSERT_EQ(es.rows.size(), 3u * 41u + 12u);
  const int split = es.Column("split"), en = es.Column("e_norm"), bd = es.Column("bound");
  for (const auto& r : es.rows) {
    if (r[split] == 1) {
      EXPECT_LE(r[en], r[bd] * (1 + 1e-12));
    }
  }

  // One training worker instead of the default two (train.threads): the same model file, and the
  // same CNN predictions on S1 and S2 (every sample's error in error_samples.csv), byte for byte
  // (docs/perception.md § Reproducibility).
  {
    std::string one_worker = kTiny;
    const std::string train_section = "[train]\n";
    one_worker.insert(one_worker.find(train_section) + train_section.size(), "threads = 1\n");
    std::ofstream(d / "tiny_1.toml") << one_worker;
    fs::copy(d / "run", d / "run_1", fs::copy_options::recursive);
    const std::string args_1 = " --scenario " + (d / "tiny_1.toml").string() + " --out " + (d / "run_1").string();
    const CmdResult tr_1 = Rcvs("train" + args_1);
    ASSERT_EQ(tr_1.status, 0) << tr_1.out;
    EXPECT_NE(tr_1.out.find("train: 4 epochs"), std::string::npos) << "the stage ran again: " << tr_1.out;
    const CmdResult em_1 = Rcvs("errmodel --force" + args_1);
    ASSERT_EQ(em_1.status, 0) << em_1.out;
    for (const char* f : {"model.rcvsnet", "error_samples.csv"})
      EXPECT_TRUE(rcvs::ReadFile(d / "run" / f, f) == rcvs::ReadFile(d / "run_1" / f, f)) << f << " differs";
  }

  // The composed map on images it has never seen: states x = x̄(t) + D⁻¹η̃ at the stamps, η̃ in the
  // safe set, rendered here (in memory, not through the dataset's PNGs) and measured with
  // PerceptionMap::Measure (single image) and MeasureBatch; the error must be within the bound the
  // errmodel stage derived for that stamp from its 41 S1 samples (measured: error / bound 0.44–0.49
  // for these six; the tiny model's errors are large, so a frame or sign error would exceed the
  // bound many times).
  {
    const rcvs::Scenario sc = rcvs::LoadScenario((d / "tiny.toml").string());
    const rcvs::guidance::NominalTrajectory nom = rcvs::guidance::NominalFromCsv(
        rcvs::ParseCsv(rcvs::ReadFile(d / "run" / "nominal.csv", "nominal"), "nominal"), "nominal");
    const rcvs::guidance::NominalInterpolator interp(nom, sc.ego.inertia_kg_m2);
    const rcvs::perception::PerceptionMap map(
        sc, rcvs::perception::PoseNet::Load(d / "run" / "model.rcvsnet", sc.camera.width_px, sc.camera.height_px));
    const rcvs::render::Renderer renderer(sc, rcvs::render::RenderOptions::FromScenario(sc, 1));
    rcvs::Vec6 Dinv;
    Dinv << rcvs::Vec3::Constant(sc.scaling.sigma_scale), rcvs::Vec3::Constant(sc.scaling.omega_scale_rad_s);
    const double r = sc.scaling.safe_set_radius;
    std::vector<rcvs::render::Image> images;
    std::vector<rcvs::Vec6> truth, single;
    std::vector<double> times;
    std::vector<rcvs::Vec3> omega_meas, sigma_ref;
    int k = 0;
    for (const auto& st : j["stamps"]) {
      const double t = st["t"].get<double>();
      for (int i = 0; i < 2; ++i, ++k) {
        rcvs::Vec6 eta = rcvs::Vec6::Zero();
        eta[k % 3] = (i == 0 ? 0.3 : -0.7) * r;  // attitude deviations of two sizes, alternating axes
        eta[3 + (k + 1) % 3] = 0.2 * r;
        const rcvs::Vec6 x = interp.State(t) + Dinv.cwiseProduct(eta);
        const auto row = std::min_element(nom.samples.begin(), nom.samples.end(),
                                          [&](const auto& a, const auto& b) { return std::abs(a.t - t) < std::abs(b.t - t); });
        rcvs::render::RenderPose pose;
        pose.t = t;
        pose.sigma_BN = x.head<3>();
        pose.r_BT_H = row->r_BT_H;
        pose.noise_seed = 1000 + k;
        images.push_back(renderer.Render(pose));
        const rcvs::Vec3 w = rcvs::perception::GyroMeasurement(sc.gyro, x.tail<3>(), 77, k);
        const rcvs::Vec6 x_hat = map.Measure(images.back(), t, w, interp.State(t).head<3>());
        const double err = (x_hat - x).cwiseQuotient(Dinv).norm();
        const double bound = st["s"].get<double>() * eta.norm() + st["l"].get<double>();
        EXPECT_LE(err, bound) << "t = " << t << ", eta~ = " << eta.transpose();
        truth.push_back(x);
        single.push_back(x_hat);
        times.push_back(t);
        omega_meas.push_back(w);
        sigma_ref.push_back(interp.State(t).head<3>());
      }
    }
    std::vector<const rcvs::render::Image*> ptrs;
    for (const auto& im : images) ptrs.push_back(&im);
    const std::vector<rcvs::Vec6> batch = map.MeasureBatch(ptrs, times, omega_meas, sigma_ref);
    ASSERT_EQ(batch.size(), single.size());
    // The CNN runs in float32: a batch of 6 and a batch of 1 take different kernel paths.
    for (size_t i = 0; i < batch.size(); ++i) EXPECT_LT((batch[i] - single[i]).norm(), 1e-6) << "batched = single";
  }

  // Nothing changed: every stage is skipped.
  const CmdResult again = Rcvs("dataset" + args);
  EXPECT_EQ(again.status, 0);
  EXPECT_NE(again.out.find("up to date, skipped"), std::string::npos) << again.out;

  // A model trained for 64x64 images is refused for a 128x128 camera, naming the problem.
  std::string big = kTiny;
  const std::string small_camera = "width_px = 64\nheight_px = 64";
  big.replace(big.find(small_camera), small_camera.size(), "width_px = 128\nheight_px = 128");
  std::ofstream(d / "big.toml") << big;
  const CmdResult wrong =
      Rcvs("errmodel --scenario " + (d / "big.toml").string() + " --out " + (d / "run").string() + " --force");
  EXPECT_EQ(wrong.status, 2) << wrong.out;
  EXPECT_NE(wrong.out.find("model.rcvsnet"), std::string::npos) << wrong.out;
  fs::remove_all(d);
}

}  // namespace
