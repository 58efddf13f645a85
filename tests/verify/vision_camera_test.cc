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

TEST(VisionCamera, TheImageIsRenderedAtTheTrueStateNotAtTheNominal) {
  Scenario s = DefaultScenario();
  s.camera.width_px = s.camera.height_px = 64;
  s.render.samples_per_pixel = 1;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const guidance::NominalInterpolator nom(nominal, s.ego.inertia_kg_m2);
  const render::Renderer renderer(s, render::RenderOptions::FromScenario(s, 1));
  const dynamics::HcwPassiveOrbit orbit = dynamics::MakeHcwOrbit(s);
  auto render_at = [&](const Vec3& sigma_BN, const Vec3& omega_BN_B, double t, std::uint64_t noise_seed) {
    render::RenderPose pose;
    pose.t = t;
    pose.sigma_BN = sigma_BN;
    pose.r_BT_H = orbit.Position(t);
    pose.omega_BN_B = omega_BN_B;
    pose.noise_seed = noise_seed;
    return renderer.Render(pose);
  };
  // A 1-epoch network on four rendered images (labels need only be valid poses).
  std::vector<render::Image> train;
  for (int i = 0; i < 4; ++i) train.push_back(render_at(nom.State(5.0 * i).head<3>(), Vec3::Zero(), 5.0 * i, 1 + i));
  std::vector<const render::Image*> images;
  std::vector<perception::RelativePose> labels(4);
  for (int i = 0; i < 4; ++i) {
    images.push_back(&train[i]);
    labels[i].r_TB_C = Vec3(30.0, 0.1 * i, 0.0);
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
  const perception::PerceptionMap map(s, perception::PoseNet::Train(images, labels, net, to));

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

}  // namespace
}  // namespace rcvs::verify
