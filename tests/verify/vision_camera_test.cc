// The camera wiring of the vision loop (docs/verify.md § Vision in the loop, step 1): the
// measurement MakeCameraMeasurement takes of a frame is the CNN's reading of the image rendered
// at the frame's TRUE state (ego attitude σ_BN of the frame, HCW position at its t, its noise
// seed), not at the nominal σ̄(t) the frame also carries.  A tiny CNN (one epoch on four images,
// 64² at 1 spp) is enough: whatever its weights, the same image gives the same estimate, and the
// image at the nominal gives another.
#include <gtest/gtest.h>

#include "dynamics/truth.h"
#include "perception/perception_map.h"
#include "render/renderer.h"
#include "verify/vision.h"

namespace rcvs::verify {
namespace {

// A 1-epoch network on four rendered images (labels need only be valid poses).
perception::PoseNet TinyNet(const std::vector<render::Image>& train) {
  std::vector<const render::Image*> images;
  std::vector<perception::RelativePose> labels(train.size());
  for (size_t i = 0; i < train.size(); ++i) {
    images.push_back(&train[i]);
    labels[i].r_TB_C = Vec3(30.0, 0.1 * static_cast<double>(i), 0.0);
  }
  perception::PoseNetOptions net;
  net.input_px = 16;
  net.crop_px = 32;
  net.base_channels = 4;
  net.hidden_units = 8;
  perception::TrainOptions to;
  to.epochs = 1;
  to.batch = 2;
  to.val_fraction = 0.5;
  return perception::PoseNet::Train(images, labels, net, to);
}

// The tiny camera of these tests (64² at 1 spp) on the default scenario, its nominal and orbit.
struct TinyCamera {
  Scenario s = [] {
    Scenario sc = DefaultScenario();
    sc.camera.width_px = sc.camera.height_px = 64;
    sc.render.samples_per_pixel = 1;
    return sc;
  }();
  guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  guidance::NominalInterpolator nom{nominal, s.ego.inertia_kg_m2};
  render::Renderer renderer{s, render::RenderOptions::FromScenario(s, 1)};
  dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(s);

  render::Image RenderAt(const Vec3& sigma_BN, const Vec3& omega_BN_B, double t, std::uint64_t noise_seed) const {
    render::RenderPose pose;
    pose.t = t;
    pose.sigma_BN = sigma_BN;
    pose.r_BT_H = orbit.Position(t);
    pose.omega_BN_B = omega_BN_B;
    pose.noise_seed = noise_seed;
    return renderer.Render(pose);
  }
  // TinyNet on four images along the nominal.
  perception::PoseNet Net() const {
    std::vector<render::Image> train;
    for (int i = 0; i < 4; ++i) train.push_back(RenderAt(nom.State(5.0 * i).head<3>(), Vec3::Zero(), 5.0 * i, 1 + i));
    return TinyNet(train);
  }
};

TEST(VisionCamera, TheImageIsRenderedAtTheTrueStateNotAtTheNominal) {
  const TinyCamera cam;
  const Scenario& s = cam.s;
  const guidance::NominalInterpolator& nom = cam.nom;
  auto render_at = [&](const Vec3& sigma_BN, const Vec3& omega_BN_B, double t, std::uint64_t noise_seed) {
    return cam.RenderAt(sigma_BN, omega_BN_B, t, noise_seed);
  };
  const perception::PerceptionMap map(s, cam.Net());

  const std::uint64_t seed = 99;
  const VisionMeasurement camera = MakeCameraMeasurement(s, map, 1, seed);
  const int run = 3;
  const long step = 7;
  const double t = 3.5;
  const Vec6 xbar = nom.State(t);
  Vec6 x = xbar;
  x.head<3>() += Vec3(0.02, -0.015, 0.01);  // ~5° off the nominal attitude
  x.tail<3>() += Vec3(1e-3, 0.0, -1e-3);
  const std::vector<Vec6> x_hat = camera({{run, step, t, x, xbar.head<3>()}});
  ASSERT_EQ(x_hat.size(), 1u);

  const Vec3 omega_any = Vec3::Zero();  // σ̂ does not depend on the gyro
  const render::Image at_true = render_at(x.head<3>(), x.tail<3>(), t, VisionNoiseSeed(seed, run, step));
  const Vec3 sigma_true = map.Measure(at_true, t, omega_any, xbar.head<3>()).head<3>();
  EXPECT_LT((x_hat[0].head<3>() - sigma_true).norm(), 1e-12);
  const render::Image at_nominal = render_at(xbar.head<3>(), xbar.tail<3>(), t, VisionNoiseSeed(seed, run, step));
  const Vec3 sigma_nominal = map.Measure(at_nominal, t, omega_any, xbar.head<3>()).head<3>();
  EXPECT_GT((x_hat[0].head<3>() - sigma_nominal).norm(), 1e-9) << "the measurement is of the nominal";
  // The gyro reads the true rate (bias + truncated noise), not the nominal's.
  const double gyro = s.gyro.bias_max_rad_s + 3 * s.gyro.noise_sigma_rad_s;
  EXPECT_LE((x_hat[0].tail<3>() - x.tail<3>()).cwiseAbs().maxCoeff(), gyro * (1 + 1e-9));
}

// The CNN's batches are 16 consecutive frames of a call, whatever the worker count: a step's 40
// frames (batches of 16, 16, 8) measured in one call on 1 and on 2 workers, and group by group in
// three calls (main's way, before rendering and the CNN overlapped across the groups), give the
// same estimates bit for bit, and each is PerceptionMap::MeasureBatch's on its group's images.
TEST(VisionCamera, EstimatesDoNotDependOnTheWorkersOrOnMeasuringTheGroupsInOneCall) {
  const TinyCamera cam;
  const Scenario& s = cam.s;
  const guidance::NominalInterpolator& nom = cam.nom;
  const perception::PerceptionMap map(s, cam.Net());

  const std::uint64_t seed = 5;
  const double t = 12.4;
  const Vec6 xbar = nom.State(t);
  std::vector<VisionFrame> frames;
  for (int r = 0; r < 40; ++r) {
    Vec6 x = xbar;
    x.head<3>() += 0.01 * Vec3(std::sin(r), std::cos(1.7 * r), std::sin(0.3 * r + 1.0));
    frames.push_back({r % 20, 62, t, x, xbar.head<3>()});
  }
  const std::vector<Vec6> one = MakeCameraMeasurement(s, map, 1, seed)(frames);
  CameraMeasurementTimes times;
  const std::vector<Vec6> two = MakeCameraMeasurement(s, map, 2, seed, &times)(frames);
  ASSERT_EQ(one.size(), frames.size());
  ASSERT_EQ(two.size(), frames.size());
  EXPECT_EQ(times.images, 40);
  EXPECT_GT(times.render_s, 0.0);
  EXPECT_GT(times.cnn_s, 0.0);
  const VisionMeasurement camera = MakeCameraMeasurement(s, map, 2, seed);
  for (int b0 = 0; b0 < 40; b0 += 16) {
    const int b1 = std::min(40, b0 + 16);
    const std::vector<VisionFrame> group(frames.begin() + b0, frames.begin() + b1);
    const std::vector<Vec6> by_group = camera(group);
    std::vector<render::Image> group_images;
    std::vector<double> ts;
    std::vector<Vec3> omega, sigma_ref;
    for (const VisionFrame& f : group) {
      group_images.push_back(cam.RenderAt(f.x.head<3>(), f.x.tail<3>(), f.t, VisionNoiseSeed(seed, f.run, f.step)));
      ts.push_back(f.t);
      omega.push_back(f.x.tail<3>());
      sigma_ref.push_back(f.sigma_ref);
    }
    std::vector<const render::Image*> ptrs;
    for (const auto& im : group_images) ptrs.push_back(&im);
    const std::vector<Vec6> batch = map.MeasureBatch(ptrs, ts, omega, sigma_ref);
    for (int i = b0; i < b1; ++i) {
      EXPECT_EQ(one[i], two[i]) << "frame " << i;
      EXPECT_EQ(one[i], by_group[i - b0]) << "frame " << i;
      EXPECT_EQ(one[i].head<3>(), batch[i - b0].head<3>()) << "frame " << i;  // ω̂ is the gyro's, not the true rate
    }
  }
}

}  // namespace
}  // namespace rcvs::verify
