// Accuracy study of the pose CNN on realistic renders (docs/perception.md "Measured"), until the
// `rcvs dataset` command exists: renders the default scenario's satellite at random times along
// the nominal with the ego attitude perturbed by up to |δσ| = 0.02 (MRP), trains on one set and
// reports the errors on an independently drawn held-out set.  Not a Google Benchmark (own main):
//   build/release/bench/perception_accuracy_bench [--train N] [--test M] [--epochs E]
//       [--input PX] [--base C] [--hidden H] [--batch B] [--lr LR] [--patience P] [--rotw W]
//       [--augment 0|1] [--threads T] [--seed S] [--cache DIR] [--save MODEL_FILE]
// Rendered sets are cached in --cache (default /tmp/rcvs_perception_cache) keyed by size and seed.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "core/scenario.h"
#include "dynamics/mrp.h"
#include "dynamics/truth.h"
#include "guidance/nominal.h"
#include "perception/pose_net.h"
#include "render/renderer.h"

namespace {

using namespace rcvs;
using perception::RelativePose;

struct Set {
  std::vector<render::Image> images;
  std::vector<RelativePose> labels;
};

// Uniform in the ball |δσ| ≤ radius.
Vec3 UniformInBall(std::mt19937_64& rng, double radius) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (;;) {
    const Vec3 v(u(rng), u(rng), u(rng));
    if (v.squaredNorm() <= 1.0) return radius * v;
  }
}

Set RenderSet(int n, std::uint64_t seed, int threads) {
  const Scenario s = DefaultScenario();
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, nominal.samples.size() - 1);
  std::vector<render::RenderPose> poses(n);
  Set set;
  set.labels.resize(n);
  set.images.resize(n);
  for (int i = 0; i < n; ++i) {
    const guidance::NominalSample& ns = nominal.samples[pick(rng)];
    const Mat3 dcm_BN = dynamics::MrpToDcm(UniformInBall(rng, 0.02)) * dynamics::MrpToDcm(ns.sigma_BN);
    poses[i] = {ns.t, dynamics::DcmToMrp(dcm_BN), ns.r_BT_H};
    const Mat3 dcm_HN = dynamics::CircularHillDcm(s.orbit, ns.t);
    const Mat3 dcm_BH = dcm_BN * dcm_HN.transpose();
    const Mat3 dcm_TN = dynamics::MrpToDcm(s.target.sigma_TH) * dcm_HN;
    set.labels[i].r_TB_C = -(dcm_BH * ns.r_BT_H);
    set.labels[i].dcm_CT = dcm_BN * dcm_TN.transpose();
  }
  // The default RenderOptions sun leaves the target dark in this geometry; light it from behind
  // the camera, 30° off the line of sight (fixed in N, as the sun is).
  const Vec3 rHat_BT_H0 = nominal.samples.front().r_BT_H.normalized();
  // (+x_H component: away from the Earth, which would eclipse a sun on the −x_H side.)
  const Vec3 sunHat_H = (rHat_BT_H0 + Vec3(0.6, 0.0, 0.2)).normalized();
  const Vec3 sunHat_N = dynamics::CircularHillDcm(s.orbit, 0.0).transpose() * sunHat_H;
  // One renderer per image so that every image gets its own sensor-noise realisation.
  std::vector<std::thread> pool;
  for (int w = 0; w < threads; ++w)
    pool.emplace_back([&, w] {
      for (int i = w; i < n; i += threads) {
        render::RenderOptions o;
        o.seed = seed * 1000003ULL + static_cast<std::uint64_t>(i);
        o.sunHat_N = sunHat_N;
        const render::Renderer r(s, o);
        set.images[i] = r.Render(poses[i]);
      }
    });
  for (auto& t : pool) t.join();
  return set;
}

void SaveSet(const std::filesystem::path& p, const Set& set) {
  std::ofstream out(p, std::ios::binary);
  const std::int32_t n = static_cast<std::int32_t>(set.images.size());
  out.write(reinterpret_cast<const char*>(&n), sizeof n);
  for (int i = 0; i < n; ++i) {
    const auto& im = set.images[i];
    out.write(reinterpret_cast<const char*>(&im.width), sizeof im.width);
    out.write(reinterpret_cast<const char*>(&im.height), sizeof im.height);
    out.write(reinterpret_cast<const char*>(im.data.data()), static_cast<std::streamsize>(im.data.size()));
    out.write(reinterpret_cast<const char*>(set.labels[i].r_TB_C.data()), 3 * sizeof(double));
    out.write(reinterpret_cast<const char*>(set.labels[i].dcm_CT.data()), 9 * sizeof(double));
  }
}

bool LoadSet(const std::filesystem::path& p, Set* set) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  std::int32_t n = 0;
  in.read(reinterpret_cast<char*>(&n), sizeof n);
  set->images.resize(n);
  set->labels.resize(n);
  for (int i = 0; i < n; ++i) {
    auto& im = set->images[i];
    in.read(reinterpret_cast<char*>(&im.width), sizeof im.width);
    in.read(reinterpret_cast<char*>(&im.height), sizeof im.height);
    im.data.resize(3 * static_cast<size_t>(im.width) * im.height);
    in.read(reinterpret_cast<char*>(im.data.data()), static_cast<std::streamsize>(im.data.size()));
    in.read(reinterpret_cast<char*>(set->labels[i].r_TB_C.data()), 3 * sizeof(double));
    in.read(reinterpret_cast<char*>(set->labels[i].dcm_CT.data()), 9 * sizeof(double));
  }
  return static_cast<bool>(in);
}

Set CachedSet(const std::filesystem::path& dir, int n, std::uint64_t seed, int threads) {
  std::filesystem::create_directories(dir);
  const auto p = dir / ("sunlit_set_" + std::to_string(n) + "_" + std::to_string(seed) + ".bin");
  Set set;
  if (LoadSet(p, &set)) return set;
  const auto t0 = std::chrono::steady_clock::now();
  set = RenderSet(n, seed, threads);
  std::fflush(stdout);
  std::printf("rendered %d images in %.1f s\n", n,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  SaveSet(p, set);
  return set;
}

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5))];
}

}  // namespace

int main(int argc, char** argv) {
  int n_train = 2000, n_test = 300, threads = 2;
  std::string cache = "/tmp/rcvs_perception_cache", save;
  perception::PoseNetOptions net;
  perception::TrainOptions train;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--train") n_train = std::atoi(v);
    else if (k == "--test") n_test = std::atoi(v);
    else if (k == "--epochs") train.epochs = std::atoi(v);
    else if (k == "--input") net.input_px = std::atoi(v);
    else if (k == "--base") net.base_channels = std::atoi(v);
    else if (k == "--hidden") net.hidden_units = std::atoi(v);
    else if (k == "--batch") train.batch = std::atoi(v);
    else if (k == "--lr") train.learning_rate = std::atof(v);
    else if (k == "--patience") train.patience = std::atoi(v);
    else if (k == "--rotw") train.rotation_weight = std::atof(v);
    else if (k == "--augment") train.augment = std::atoi(v) != 0;
    else if (k == "--threads") threads = std::atoi(v);
    else if (k == "--seed") train.seed = std::strtoull(v, nullptr, 10);
    else if (k == "--cache") cache = v;
    else if (k == "--save") save = v;
    else {
      std::fprintf(stderr, "unknown flag %s\n", k.c_str());
      return 2;
    }
  }
  train.threads = threads;
  const Set tr = CachedSet(cache, n_train, 11, threads);
  const Set te = CachedSet(cache, n_test, 12, threads);
  std::vector<const render::Image*> tr_img, te_img;
  for (const auto& im : tr.images) tr_img.push_back(&im);
  for (const auto& im : te.images) te_img.push_back(&im);

  train.on_epoch = [](const perception::EpochStats& e) {
    std::printf("epoch %3d  train %.4f  val %.4f (pos %.4f rot %.4f)  lr %.2e  %.1f s%s\n", e.epoch, e.train_loss,
                e.val_loss, e.val_position_loss, e.val_rotation_loss, e.learning_rate, e.seconds, e.best ? "  *" : "");
    std::fflush(stdout);
  };
  const auto t0 = std::chrono::steady_clock::now();
  perception::PoseNet model = perception::PoseNet::Train(tr_img, tr.labels, net, train);
  const double train_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!save.empty()) {
    model.Save(save);
    const auto reloaded = perception::PoseNet::Load(save, tr.images[0].width, tr.images[0].height).Predict(te_img);
    const auto direct = model.Predict(te_img);
    bool same = true;
    for (size_t i = 0; i < direct.size(); ++i)
      same = same && direct[i].r_TB_C == reloaded[i].r_TB_C && direct[i].dcm_CT == reloaded[i].dcm_CT;
    std::printf("saved %s; reloaded predictions %s\n", save.c_str(), same ? "bitwise identical" : "DIFFER");
  }

  const auto pred = model.Predict(te_img);
  std::vector<double> att_deg, dir_deg, range_m, range_pct;
  for (size_t i = 0; i < pred.size(); ++i) {
    const RelativePose& l = te.labels[i];
    att_deg.push_back(perception::RotationAngleBetween(l.dcm_CT, pred[i].dcm_CT) * kRadToDeg);
    const Vec3 a = l.r_TB_C.normalized(), b = pred[i].r_TB_C.normalized();
    dir_deg.push_back(std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg);
    range_m.push_back(std::abs(l.r_TB_C.norm() - pred[i].r_TB_C.norm()));
    range_pct.push_back(100.0 * range_m.back() / l.r_TB_C.norm());
  }
  std::printf("train %d images, %.1f s; held-out %d images\n", n_train, train_s, n_test);
  std::printf("attitude error  [deg] median %.3f  p95 %.3f  max %.3f\n", Quantile(att_deg, 0.5),
              Quantile(att_deg, 0.95), Quantile(att_deg, 1.0));
  std::printf("direction error [deg] median %.3f  p95 %.3f  max %.3f\n", Quantile(dir_deg, 0.5),
              Quantile(dir_deg, 0.95), Quantile(dir_deg, 1.0));
  std::printf("range error     [m]   median %.3f  p95 %.3f  max %.3f  (p95 %.2f %% of range)\n",
              Quantile(range_m, 0.5), Quantile(range_m, 0.95), Quantile(range_m, 1.0), Quantile(range_pct, 0.95));
  // Spread of the labels themselves, to judge the errors against.
  std::vector<double> att_spread;
  for (const auto& l : te.labels) att_spread.push_back(perception::RotationAngleBetween(te.labels[0].dcm_CT, l.dcm_CT) * kRadToDeg);
  std::printf("label attitude spread vs first label [deg] median %.3f  max %.3f\n", Quantile(att_spread, 0.5),
              Quantile(att_spread, 1.0));
  model.set_inference_threads(1);
  const auto t1 = std::chrono::steady_clock::now();
  for (int k = 0; k < 200; ++k) (void)model.Predict(*te_img[k % te_img.size()]);
  std::printf("inference batch 1: %.3f ms/image (1 thread)\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count() / 200);
  return 0;
}
