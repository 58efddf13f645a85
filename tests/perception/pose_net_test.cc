// Tests of the pose CNN (src/perception/pose_net.h).  The images are synthesised directly (no
// renderer, so the whole file runs in seconds): a bright disc whose centre is the pinhole
// projection of r_TB_C and whose radius is inversely proportional to the range, plus a small
// dot on a circle around it at the roll angle of dcm_CT about the boresight.  Training on 48×48
// images with a 16 px network input keeps each run to about a second.
// 256 images (192 train, 64 validation), so that the validation loss is meaningful.
#include "perception/pose_net.h"

#include <cstring>

#include <gtest/gtest.h>

#include "core/hash.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <latch>
#include <random>
#include <thread>
#include <string>

#include "core/error.h"
#include "dynamics/mrp.h"

namespace rcvs::perception {
namespace {

namespace fs = std::filesystem;

constexpr int kSide = 48;             // [px] image width = height
constexpr double kFocalPx = 40.0;     // [px] pinhole focal length of the synthetic camera

struct Sample {
  render::Image image;
  RelativePose label;
};

Mat3 RollAboutBoresight(double angle_rad) {
  const double c = std::cos(angle_rad), s = std::sin(angle_rad);
  Mat3 r;
  r << 1, 0, 0, 0, c, -s, 0, s, c;
  return r;
}

// One synthetic sample; every label component changes the pixels.
Sample MakeSample(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> ang(-0.12, 0.12), range(20.0, 30.0), roll(-0.6, 0.6);
  Sample s;
  const double y_over_x = ang(rng), z_over_x = ang(rng), range_m = range(rng), roll_rad = roll(rng);
  s.label.r_TB_C = range_m * Vec3(1.0, y_over_x, z_over_x).normalized();
  s.label.dcm_CT = RollAboutBoresight(roll_rad);
  // Image right is −y_C, down is −z_C (docs/rendering.md).
  const double uc = 0.5 * kSide - kFocalPx * y_over_x, vc = 0.5 * kSide - kFocalPx * z_over_x;
  const double radius = 100.0 / range_m;  // [px] 3.3 .. 5
  const double ud = uc + 1.6 * radius * std::cos(roll_rad), vd = vc + 1.6 * radius * std::sin(roll_rad);
  s.image.width = s.image.height = kSide;
  s.image.data.assign(3 * kSide * kSide, 0);
  std::normal_distribution<double> noise(0.0, 3.0);
  for (int v = 0; v < kSide; ++v)
    for (int u = 0; u < kSide; ++u) {
      const double du = u + 0.5 - uc, dv = v + 0.5 - vc, eu = u + 0.5 - ud, ev = v + 0.5 - vd;
      double g = 10.0;
      if (du * du + dv * dv < radius * radius) g = 200.0;
      if (eu * eu + ev * ev < 1.5 * 1.5) g = 255.0;
      for (int c = 0; c < 3; ++c)
        s.image.data[3 * (v * kSide + u) + c] = static_cast<std::uint8_t>(std::clamp(g + noise(rng), 0.0, 255.0));
    }
  return s;
}

std::vector<Sample> MakeDataset(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Sample> v;
  for (int i = 0; i < n; ++i) v.push_back(MakeSample(rng));
  return v;
}

std::vector<const render::Image*> Images(const std::vector<Sample>& d) {
  std::vector<const render::Image*> v;
  for (const auto& s : d) v.push_back(&s.image);
  return v;
}
std::vector<RelativePose> Labels(const std::vector<Sample>& d) {
  std::vector<RelativePose> v;
  for (const auto& s : d) v.push_back(s.label);
  return v;
}

PoseNetOptions TinyNet() {
  PoseNetOptions o;
  o.input_px = 16;
  o.crop_px = 32;  // exercises the centroid window: 32×32 of the 48×48 image, area-averaged 2×2
  o.base_channels = 8;
  o.hidden_units = 32;
  return o;
}

TrainOptions TinyTraining() {
  TrainOptions o;
  o.epochs = 25;
  o.batch = 8;
  o.learning_rate = 3e-3;
  o.val_fraction = 0.25;
  o.patience = 100;
  o.threads = 1;
  o.seed = 7;
  return o;
}

const std::vector<Sample>& Dataset() {
  static const std::vector<Sample> d = MakeDataset(256, 42);
  return d;
}

struct Trained {
  PoseNet net;
  std::vector<EpochStats> curve;
};
const Trained& TrainedOnce() {
  static const Trained t = [] {
    std::vector<EpochStats> curve;
    PoseNet net = PoseNet::Train(Images(Dataset()), Labels(Dataset()), TinyNet(), TinyTraining(), &curve);
    return Trained{std::move(net), std::move(curve)};
  }();
  return t;
}

fs::path TempPath(const std::string& name) {
  return fs::temp_directory_path() / ("rcvs_pose_net_test_" + std::to_string(::getpid()) + "_" + name);
}

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
void WriteBytes(const fs::path& p, const std::string& b) {
  std::ofstream out(p, std::ios::binary);
  out << b;
}

TEST(PoseNetOptions, DefaultsAreValid) {
  EXPECT_FALSE(PoseNetOptions{}.Validate().has_value());
  EXPECT_FALSE(TrainOptions{}.Validate().has_value());
}

// Every [train] setting reaches the options (the time limit in seconds).
TEST(PoseNetOptions, TrainOptionsFromConfigTakeEveryTrainSetting) {
  const TrainConfig tc{
      .epochs = 7, .batch = 5, .learning_rate = 3e-4, .val_fraction = 0.25, .patience = 3, .threads = 3, .shards = 4,
      .portable_kernels = false, .max_minutes = 1.5};
  const TrainOptions o = TrainOptions::FromConfig(tc);
  EXPECT_EQ(o.epochs, 7);
  EXPECT_EQ(o.batch, 5);
  EXPECT_EQ(o.learning_rate, 3e-4);
  EXPECT_EQ(o.val_fraction, 0.25);
  EXPECT_EQ(o.patience, 3);
  EXPECT_EQ(o.threads, 3);
  EXPECT_EQ(o.shards, 4);
  EXPECT_FALSE(o.portable_kernels);
  EXPECT_EQ(o.max_seconds, 90.0);
}

TEST(PoseNetOptions, RejectsInputSizeThatIsNotAPowerOfTwo) {
  PoseNetOptions o;
  o.input_px = 48;
  EXPECT_EQ(o.Validate().value(), "PoseNetOptions::input_px = 48. Violated: input_px is a power of 2 in 8..512");
  TrainOptions t;
  t.batch = 1;
  EXPECT_EQ(t.Validate().value(), "TrainOptions::batch = 1. Violated: batch >= 2");
}

TEST(SixDRotation, RoundTripsAKnownDcm) {
  const Mat3 dcm = dynamics::MrpToDcm(Vec3(0.1, -0.2, 0.3));
  const Mat3 back = RotationFromSixD(SixDFromRotation(dcm));
  EXPECT_LT((back - dcm).norm(), 1e-14);
  EXPECT_LT(RotationAngleBetween(dcm, back), 1e-7);
}

TEST(SixDRotation, GramSchmidtGivesAProperRotation) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int k = 0; k < 100; ++k) {
    Eigen::Matrix<double, 6, 1> a;
    for (int i = 0; i < 6; ++i) a[i] = n(rng);
    const Mat3 r = RotationFromSixD(a);
    EXPECT_LT((r.transpose() * r - Mat3::Identity()).norm(), 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    // The first column keeps the direction of a1; the second stays in the plane of a1, a2.
    EXPECT_LT((r.col(0) - a.head<3>().normalized()).norm(), 1e-12);
    EXPECT_NEAR(r.col(2).dot(a.tail<3>()), 0.0, 1e-12);
  }
  Eigen::Matrix<double, 6, 1> parallel;
  parallel << 1, 0, 0, 2, 0, 0;
  EXPECT_THROW(RotationFromSixD(parallel), std::invalid_argument);
}

TEST(SixDRotation, AngleBetweenMatchesAKnownRotation) {
  EXPECT_NEAR(RotationAngleBetween(Mat3::Identity(), RollAboutBoresight(0.3)), 0.3, 1e-12);
  EXPECT_NEAR(RotationAngleBetween(Mat3::Identity(), RollAboutBoresight(1e-6)), 1e-6, 1e-15);
}

TEST(LineOfSightDcm, TakesTheBoresightOntoTheLineOfSight) {
  const Vec3 r_TB_C(25.0, -3.0, 2.0);
  const Mat3 dcm_CL = LineOfSightDcm(r_TB_C);
  EXPECT_LT((dcm_CL * Vec3::UnitX() - r_TB_C.normalized()).norm(), 1e-15);
  EXPECT_LT((dcm_CL.transpose() * dcm_CL - Mat3::Identity()).norm(), 1e-15);
  EXPECT_NEAR(dcm_CL.determinant(), 1.0, 1e-15);
  // The smallest such rotation: its axis is perpendicular to the boresight.
  EXPECT_NEAR(RotationAngleBetween(Mat3::Identity(), dcm_CL), std::acos(r_TB_C.normalized().x()), 1e-12);
  EXPECT_LT((LineOfSightDcm(Vec3(7.0, 0.0, 0.0)) - Mat3::Identity()).norm(), 1e-15);
  EXPECT_THROW(LineOfSightDcm(Vec3(-1.0, 0.0, 0.0)), std::invalid_argument);
}

TEST(PoseNet, TrainingOnATinyDatasetReducesTheLoss) {
  const auto& curve = TrainedOnce().curve;
  ASSERT_EQ(curve.size(), 25u);
  EXPECT_LT(curve.back().train_loss, 0.5 * curve.front().train_loss);
  double best_val = 1e300;
  for (const auto& e : curve) best_val = std::min(best_val, e.val_loss);
  EXPECT_LT(best_val, 0.9 * curve.front().val_loss);
  // The cosine schedule decays the step size.
  EXPECT_LT(curve.back().learning_rate, 0.1 * curve.front().learning_rate);
}

TEST(PoseNet, PredictionsAreProperPosesInFrontOfTheCamera) {
  const auto poses = TrainedOnce().net.Predict(Images(Dataset()));
  ASSERT_EQ(poses.size(), Dataset().size());
  for (const auto& p : poses) {
    EXPECT_GT(p.r_TB_C.x(), 0.0);
    EXPECT_LT((p.dcm_CT.transpose() * p.dcm_CT - Mat3::Identity()).norm(), 1e-9);
  }
  // Single-image inference is the batched one.
  // Single-image inference is the batched one up to float rounding (the convolution kernels
  // that oneDNN picks depend on the batch size).
  const RelativePose one = TrainedOnce().net.Predict(Dataset()[5].image);
  EXPECT_LT((one.r_TB_C - poses[5].r_TB_C).norm(), 1e-4);
  EXPECT_LT((one.dcm_CT - poses[5].dcm_CT).norm(), 1e-5);
}

TEST(PoseNet, SaveLoadRoundTripGivesBitwiseIdenticalOutputs) {
  const PoseNet& net = TrainedOnce().net;
  const fs::path path = TempPath("roundtrip.rcvsnet");
  net.Save(path);
  const PoseNet loaded = PoseNet::Load(path, kSide, kSide);
  EXPECT_EQ(loaded.options().input_px, 16);
  EXPECT_EQ(loaded.options().base_channels, 8);
  EXPECT_EQ(loaded.options().crop_px, 32);
  const auto a = net.Predict(Images(Dataset())), b = loaded.Predict(Images(Dataset()));
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].r_TB_C, b[i].r_TB_C) << i;
    EXPECT_EQ(a[i].dcm_CT, b[i].dcm_CT) << i;
  }
  fs::remove(path);
}

TEST(PoseNet, LoadNamesTheProblemOfABadFile) {
  const fs::path good = TempPath("good.rcvsnet"), bad = TempPath("bad.rcvsnet");
  TrainedOnce().net.Save(good);
  const std::string bytes = ReadBytes(good);
  auto message = [&](const std::string& content, int w, int h) -> std::string {
    WriteBytes(bad, content);
    try {
      (void)PoseNet::Load(bad, w, h);
    } catch (const InputError& e) {
      return e.what();
    }
    return "(no error)";
  };
  const std::string where = "model file '" + bad.string() + "'";
  EXPECT_EQ(message(bytes, 128, 128),
            where + " takes 48x48 px images, expected 128x128 px (camera.width_px x camera.height_px)");
  std::string v2 = bytes;
  v2[8] = 2;  // the little-endian u32 format version follows the 8-byte magic
  EXPECT_EQ(message(v2, kSide, kSide), where + " has format version 2; this build reads version 1");
  const std::string cut = bytes.substr(0, bytes.size() / 2);
  EXPECT_NE(message(cut, kSide, kSide).find(" is truncated or has trailing bytes: the header announces "),
            std::string::npos);
  EXPECT_EQ(message(bytes.substr(0, 20), kSide, kSide), where + " is truncated (header incomplete)");
  std::string flipped = bytes;
  flipped[bytes.size() - 100] ^= 0x5a;
  EXPECT_EQ(message(flipped, kSide, kSide), where + " is corrupt (weights checksum mismatch)");
  EXPECT_EQ(message("not a model", kSide, kSide), where + " is not an RCVS pose-network file (bad magic)");
  // The weights' checksum (the u64 just before the payload, after its u64 size) is FNV-1a; a file
  // written before the hash's offset basis was corrected carries the short basis's checksum and
  // still loads, any other value does not.
  size_t at = 0;
  for (size_t off = 0; off + 16 <= bytes.size(); ++off) {
    std::uint64_t size;
    std::memcpy(&size, bytes.data() + off, sizeof size);
    if (off + 16 + size == bytes.size()) {
      at = off + 8;
      break;
    }
  }
  ASSERT_GT(at, 0u);
  const std::string payload = bytes.substr(at + 8);
  std::uint64_t stored;
  std::memcpy(&stored, bytes.data() + at, sizeof stored);
  EXPECT_EQ(stored, Fnv1a64(payload));
  std::string old_file = bytes;
  const std::uint64_t short_basis = Fnv1a64(payload, 1469598103934665603ull);
  std::memcpy(old_file.data() + at, &short_basis, sizeof short_basis);
  EXPECT_EQ(message(old_file, kSide, kSide), "(no error)");
  std::string other = bytes;
  const std::uint64_t wrong = stored ^ 1u;
  std::memcpy(other.data() + at, &wrong, sizeof wrong);
  EXPECT_EQ(message(other, kSide, kSide), where + " is corrupt (weights checksum mismatch)");
  EXPECT_THROW((void)PoseNet::Load(TempPath("missing.rcvsnet"), kSide, kSide), InputError);
  fs::remove(good);
  fs::remove(bad);
}

TEST(PoseNet, SameSeedGivesIdenticalPredictions) {
  TrainOptions o = TinyTraining();
  o.epochs = 4;
  const auto d = Dataset();
  const PoseNet a = PoseNet::Train(Images(d), Labels(d), TinyNet(), o);
  const PoseNet b = PoseNet::Train(Images(d), Labels(d), TinyNet(), o);
  const auto pa = a.Predict(Images(d)), pb = b.Predict(Images(d));
  for (size_t i = 0; i < pa.size(); ++i) {
    ASSERT_EQ(pa[i].r_TB_C, pb[i].r_TB_C) << i;
    ASSERT_EQ(pa[i].dcm_CT, pb[i].dcm_CT) << i;
  }
  o.seed = 8;
  const PoseNet c = PoseNet::Train(Images(d), Labels(d), TinyNet(), o);
  EXPECT_NE(c.Predict(d[0].image).r_TB_C, pa[0].r_TB_C);
}

// `rcvs sweep --jobs N` trains several CNNs in one process at once.  LibTorch's default random
// generator is one per process, so each training must draw its weights and augmentation noise as
// if it were alone: two trainings started together (other seeds, so that interleaved draws would
// show) give bitwise the predictions of each trained alone.
TEST(PoseNet, TrainingsRunningAtOnceInOneProcessGiveTheLoneTrainingsPredictions) {
  TrainOptions a = TinyTraining(), b = TinyTraining();
  a.epochs = b.epochs = 4;
  ASSERT_TRUE(a.augment && a.extra_noise_fraction > 0.0);  // the augmentation draws noise at every step
  b.seed = 8;
  const auto d = Dataset();
  const auto lone_a = PoseNet::Train(Images(d), Labels(d), TinyNet(), a).Predict(Images(d));
  const auto lone_b = PoseNet::Train(Images(d), Labels(d), TinyNet(), b).Predict(Images(d));
  std::vector<RelativePose> at_once_a, at_once_b;
  std::latch start(2);
  auto train = [&](const TrainOptions& o, std::vector<RelativePose>* out) {
    start.arrive_and_wait();
    *out = PoseNet::Train(Images(d), Labels(d), TinyNet(), o).Predict(Images(d));
  };
  std::thread ta(train, a, &at_once_a), tb(train, b, &at_once_b);
  ta.join();
  tb.join();
  ASSERT_EQ(at_once_a.size(), lone_a.size());
  ASSERT_EQ(at_once_b.size(), lone_b.size());
  for (size_t i = 0; i < lone_a.size(); ++i) {
    ASSERT_EQ(at_once_a[i].r_TB_C, lone_a[i].r_TB_C) << i;
    ASSERT_EQ(at_once_a[i].dcm_CT, lone_a[i].dcm_CT) << i;
    ASSERT_EQ(at_once_b[i].r_TB_C, lone_b[i].r_TB_C) << i;
    ASSERT_EQ(at_once_b[i].dcm_CT, lone_b[i].dcm_CT) << i;
  }
}

// The predictions as bytes (r_TB_C and dcm_CT of each), for byte-equality checks.
std::string PredictionBytes(const std::vector<RelativePose>& poses) {
  std::string b;
  for (const auto& p : poses) {
    b.append(reinterpret_cast<const char*>(p.r_TB_C.data()), 3 * sizeof(double));
    b.append(reinterpret_cast<const char*>(p.dcm_CT.data()), 9 * sizeof(double));
  }
  return b;
}

// Held-out images (another seed), more than two inference chunks of 64.
const std::vector<Sample>& HeldOut() {
  static const std::vector<Sample> d = MakeDataset(150, 43);
  return d;
}

TrainOptions ShardedTraining() {
  TrainOptions o = TinyTraining();
  o.epochs = 4;
  o.shards = 4;
  return o;
}

// The gradient of a batch is the sum of its shards' in shard order: the model file does not
// depend on how many workers compute the shards, nor the predictions on how many workers run
// the chunks (docs/perception.md § Reproducibility).
TEST(PoseNet, ModelFileAndPredictionsDoNotDependOnTheWorkerCount) {
  const auto d = Dataset();
  TrainOptions o = ShardedTraining();
  const fs::path p1 = TempPath("workers1.rcvsnet"), p2 = TempPath("workers2.rcvsnet");
  o.threads = 1;
  PoseNet one = PoseNet::Train(Images(d), Labels(d), TinyNet(), o);
  o.threads = 2;
  PoseNet two = PoseNet::Train(Images(d), Labels(d), TinyNet(), o);
  one.Save(p1);
  two.Save(p2);
  const std::string b1 = ReadBytes(p1), b2 = ReadBytes(p2);
  EXPECT_GT(b1.size(), 1000u);
  EXPECT_TRUE(b1 == b2) << "the model files of 1 and 2 workers differ";
  two.set_inference_threads(2);
  EXPECT_TRUE(PredictionBytes(one.Predict(Images(HeldOut()))) == PredictionBytes(two.Predict(Images(HeldOut()))))
      << "the predictions of 1 and 2 workers differ";
  fs::remove(p1);
  fs::remove(p2);
}

// The child process of the next test: trains ShardedTraining() on 2 workers with the kernels
// RCVS_POSE_NET_CHILD_PORTABLE (1 or 0) asks for, writes the model file to
// RCVS_POSE_NET_CHILD_OUT and the held-out predictions to that path + ".poses".
TEST(PoseNetKernelsChild, TrainsAndWritesTheModelAndPredictions) {
  const char* out = std::getenv("RCVS_POSE_NET_CHILD_OUT");
  const char* portable = std::getenv("RCVS_POSE_NET_CHILD_PORTABLE");
  if (out == nullptr || portable == nullptr)
    GTEST_SKIP() << "the child process of PoseNet.ModelFilesAreEqualWithTheIsaPinnedToAvx2AndLeftToTheCpu";
  SelectKernels(std::string(portable) == "1");
  const auto d = Dataset();
  TrainOptions o = ShardedTraining();
  o.threads = 2;
  o.portable_kernels = std::string(portable) == "1";
  const PoseNet net = PoseNet::Train(Images(d), Labels(d), TinyNet(), o);
  net.Save(out);
  WriteBytes(std::string(out) + ".poses", PredictionBytes(net.Predict(Images(HeldOut()))));
}

// An AVX2 machine, emulated on an AVX-512 one (the libraries' own variables cap oneDNN, ATen and
// OpenBLAS at AVX2 from the start of a process), trains byte for byte the model file of the
// machine left to itself when the kernels are portable; left native they differ, which is what
// the pin is for.  Each training runs in a child process (this test binary, filtered to the
// test above), because the libraries read their choice once per process.
TEST(PoseNet, ModelFilesAreEqualWithTheIsaPinnedToAvx2AndLeftToTheCpu) {
  if (!__builtin_cpu_supports("avx512f"))
    GTEST_SKIP() << "the CPU has no AVX-512, so an AVX2 pin changes nothing to compare";
  char exe[4096] = {};
  ASSERT_GT(readlink("/proc/self/exe", exe, sizeof(exe) - 1), 0);
  auto train = [&](bool portable, bool as_avx2) {
    const fs::path out = TempPath(std::string("child_") + (portable ? "portable" : "native") + (as_avx2 ? "_avx2" : "_cpu"));
    std::string cmd = "env -u ATEN_CPU_CAPABILITY -u DNNL_MAX_CPU_ISA -u ONEDNN_MAX_CPU_ISA -u OPENBLAS_CORETYPE ";
    if (as_avx2) cmd += "DNNL_MAX_CPU_ISA=AVX2 ATEN_CPU_CAPABILITY=avx2 OPENBLAS_CORETYPE=Haswell ";
    cmd += "RCVS_POSE_NET_CHILD_OUT=" + out.string() + " RCVS_POSE_NET_CHILD_PORTABLE=" + (portable ? "1" : "0") + " " +
           exe + " --gtest_filter=PoseNetKernelsChild.TrainsAndWritesTheModelAndPredictions > " + out.string() +
           ".log 2>&1";
    const int status = std::system(cmd.c_str());
    EXPECT_EQ(status, 0) << cmd << "\n" << ReadBytes(out.string() + ".log");
    std::pair<std::string, std::string> r{ReadBytes(out), ReadBytes(out.string() + ".poses")};
    for (const std::string ext : {"", ".poses", ".log"}) fs::remove(out.string() + ext);
    return r;
  };
  const auto portable_avx2 = train(true, true), portable_cpu = train(true, false);
  ASSERT_GT(portable_cpu.first.size(), 1000u);
  EXPECT_TRUE(portable_avx2.first == portable_cpu.first) << "portable kernels: the model files differ";
  EXPECT_TRUE(portable_avx2.second == portable_cpu.second) << "portable kernels: the predictions differ";
  const auto native_avx2 = train(false, true), native_cpu = train(false, false);
  EXPECT_FALSE(native_avx2.first == native_cpu.first) << "native kernels: AVX2 and AVX-512 trained the same file";
}

// The libraries read their kernel choice once: a later request for the other one is refused
// with the setting's name, the same one again is not.
TEST(PoseNetKernels, TheFirstChoiceHoldsForTheProcess) {
  SelectKernels(true);
  if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) EXPECT_EQ(KernelsInEffect(), "portable (AVX2)");
  EXPECT_NO_THROW(SelectKernels(true));
  try {
    SelectKernels(false);
    FAIL();
  } catch (const RunError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("train.portable_kernels = false: the process already runs portable", 0), 0u)
        << e.what();
  }
}

TEST(PoseNet, RejectsMismatchedLabelsAndImageSizes) {
  const auto d = Dataset();
  auto labels = Labels(d);
  labels.pop_back();
  try {
    (void)PoseNet::Train(Images(d), labels, TinyNet(), TinyTraining());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "PoseNet::Train: 256 images but 255 labels");
  }
  render::Image small;
  small.width = small.height = 16;
  small.data.assign(3 * 16 * 16, 0);
  try {
    (void)TrainedOnce().net.Predict(small);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "PoseNet: image 0 is 16x16 px, the model takes 48x48 px");
  }
}

}  // namespace
}  // namespace rcvs::perception
