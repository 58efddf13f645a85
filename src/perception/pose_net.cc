// The only file of RCVS that includes LibTorch headers (STYLE: third-party headers stay in .cc
// files): the network, its training loop, inference and the model file.  docs/perception.md is
// the reference for every equation tagged (P·) below.
#include "perception/pose_net.h"

#include <malloc.h>
#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <functional>
#include <mutex>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "core/blas.h"
#include "core/error.h"
#include "core/hash.h"
#include "core/io.h"
#include "core/parallel.h"

namespace rcvs::perception {

namespace {

using Vec6d = Eigen::Matrix<double, 6, 1>;

constexpr int kOutputs = 9;          // 3 standardised position targets (P1) + 6-D rotation (P3)
constexpr int kInferenceChunk = 64;  // images per forward pass in Predict (bounded memory)
constexpr int kValidationChunk = 256;  // validation images per forward pass
// Floors of the standardisation (P1) of y/x, z/x [-] (0.06°) and ln|r| [-] (1 % of the range).
constexpr std::array<double, 3> kTargetStdFloor = {1e-3, 1e-3, 1e-2};
constexpr double kCropThresholdDn = 16.0;  // [DN] gray level that counts for the window centroid
constexpr char kMagic[8] = {'R', 'C', 'V', 'S', 'P', 'N', 'E', 'T'};

// The CPU kernels (docs/perception.md § Reproducibility): chosen once per process, before the
// first LibTorch operation, because each library reads its choice once.
constexpr int kDnnlCpuIsaAvx2 = 0x7;  // dnnl_cpu_isa_avx2 of oneDNN 2.x's dnnl_types.h
constexpr char kPortableOpenBlasCore[] = "Haswell";  // OpenBLAS's AVX2 + FMA kernels

struct KernelChoice {
  std::mutex mutex;
  bool chosen = false;
  bool portable = false;
  std::string in_effect = "not chosen yet";
};
KernelChoice& Kernels() {
  static KernelChoice k;
  return k;
}

// Pins the three libraries that pick kernels by instruction set to AVX2: ATen's vectorised
// kernels (ATEN_CPU_CAPABILITY, read at its first dispatch), oneDNN's JIT convolutions
// (dnnl_set_max_cpu_isa, refused once oneDNN has generated a kernel) and OpenBLAS's GEMM.
// Returns what is in effect.  Throws RunError when a library has already chosen.
std::string PinKernelsToAvx2() {
  if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return "portable unavailable (no AVX2)";
  using SetIsa = int (*)(int);
  const auto set_isa = reinterpret_cast<SetIsa>(FindLoadedSymbol("libdnnl.so.2", "dnnl_set_max_cpu_isa"));
  if (set_isa == nullptr) return "portable unavailable (oneDNN's dnnl_set_max_cpu_isa not found)";
  if (set_isa(kDnnlCpuIsaAvx2) != 0)
    throw RunError("train.portable_kernels: oneDNN refused the AVX2 pin (dnnl_set_max_cpu_isa): it has already "
                   "generated kernels in this process");
  {
    // ATen reads the variable at its first dispatch, which a reduction makes happen here; the
    // environment is then restored (child processes see the user's).
    const char* user = std::getenv("ATEN_CPU_CAPABILITY");
    const std::string saved = user != nullptr ? user : "";
    setenv("ATEN_CPU_CAPABILITY", "avx2", 1);
    (void)torch::ones({16}).sum().item<float>();
    if (user != nullptr) {
      setenv("ATEN_CPU_CAPABILITY", saved.c_str(), 1);
    } else {
      unsetenv("ATEN_CPU_CAPABILITY");
    }
  }
  const std::string core = SelectOpenBlasCore(kPortableOpenBlasCore);
  if (!core.empty() && core != kPortableOpenBlasCore)
    throw RunError("train.portable_kernels: OpenBLAS runs its " + core + " kernels after selecting " +
                   kPortableOpenBlasCore);
  return "portable (AVX2)";
}

// Process-wide runtime settings that matter for LibTorch 1.13 (docs/perception.md § Algorithm, Runtime):
// glibc returns every large tensor buffer to the OS via mmap/munmap, which makes training ~3x
// slower; OpenBLAS's own thread pool fights the workers; and every LibTorch operation runs on
// one intra-op thread, the parallelism being whole shards and chunks on workers, so that no
// float sum depends on a thread count.  Once per process, before the first LibTorch operation.
void ConfigureRuntimeOnce() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    SetOpenBlasThreads(1);
    torch::set_num_threads(1);
  });
}

void ChooseKernels(bool portable, bool explicit_request) {
  KernelChoice& k = Kernels();
  std::lock_guard<std::mutex> lock(k.mutex);
  if (k.chosen) {
    if (explicit_request && portable != k.portable)
      throw RunError(std::string("train.portable_kernels = ") + (portable ? "true" : "false") +
                     ": the process already runs " + k.in_effect +
                     " kernels, chosen at its first use of LibTorch; one process runs one choice");
    return;
  }
  k.in_effect = portable ? PinKernelsToAvx2() : "native";
  k.portable = portable;
  k.chosen = true;
  ConfigureRuntimeOnce();
}

// The default choice (portable) if nothing chose before; every entry point calls it first.
void EnsureKernels() { ChooseKernels(true, false); }

// A worker's first LibTorch call: its OpenMP thread count follows the process's (1), which a
// new thread does not inherit (LibTorch sets it lazily per thread; oneDNN reads it directly).
void OneTorchThreadHere() { (void)torch::get_num_threads(); }

// f(i) for i in [0, n) on `threads` workers (inline when one is enough): each f(i) writes only
// its own slot, so the results do not depend on the worker count.
template <class F>
void OnWorkers(int n, int threads, F&& f) {
  if (threads <= 1 || n <= 1) {
    for (int i = 0; i < n; ++i) f(i);
    return;
  }
  ParallelFor(n, threads, [&](int i) {
    OneTorchThreadHere();
    f(i);
  });
}

// The training's workers, started once per training instead of once per step (ParallelFor starts
// and joins its threads at every call, ~7000 times in the default training): the calling thread
// and threads − 1 helpers, which block on a condition variable between rounds.  Run(n, f) runs
// f(i) for every i in [0, n), each on whichever member takes it next (an atomic index), and
// returns when all have finished; the first exception is rethrown on the caller.  Each f(i)
// writes only its own slot and runs on one LibTorch thread, so the results do not depend on the
// number of members nor on which member ran which i.
class Team {
 public:
  explicit Team(int threads) {
    OneTorchThreadHere();  // the caller computes shards too
    for (int w = 1; w < threads; ++w) helpers_.emplace_back([this] { Serve(); });
  }
  Team(const Team&) = delete;
  Team& operator=(const Team&) = delete;
  ~Team() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      quit_ = true;
    }
    wake_.notify_all();
    for (auto& t : helpers_) t.join();
  }

  template <class F>
  void Run(int n, F&& f) {
    if (helpers_.empty() || n <= 1) {
      for (int i = 0; i < n; ++i) f(i);
      return;
    }
    std::function<void(int)> job = std::forward<F>(f);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = &job;
      n_ = n;
      next_ = 0;
      stop_ = false;
      first_ = nullptr;
      busy_ = static_cast<int>(helpers_.size());
      ++round_;
    }
    wake_.notify_all();
    Work();
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return busy_ == 0; });
    job_ = nullptr;
    if (first_) std::rethrow_exception(first_);
  }

 private:
  void Work() {
    for (int i = next_++; i < n_ && !stop_.load(); i = next_++) {
      try {
        (*job_)(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex_);
        if (!first_) first_ = std::current_exception();
        stop_.store(true);
      }
    }
  }
  void Serve() {
    OneTorchThreadHere();
    std::uint64_t seen = 0;
    for (;;) {
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return quit_ || round_ != seen; });
        if (quit_) return;
        seen = round_;
      }
      Work();
      std::lock_guard<std::mutex> lock(mutex_);
      if (--busy_ == 0) done_.notify_one();
    }
  }

  std::vector<std::thread> helpers_;
  std::mutex mutex_, error_mutex_;
  std::condition_variable wake_, done_;
  std::function<void(int)>* job_ = nullptr;
  int n_ = 0;
  std::atomic<int> next_{0};
  std::atomic<bool> stop_{false};
  std::exception_ptr first_;
  int busy_ = 0;
  std::uint64_t round_ = 0;
  bool quit_ = false;
};

// LibTorch's default generator is one per process, and `rcvs sweep --jobs N` (or Python threads)
// trains several CNNs in one process at once: drawn from it, their weights and augmentation noise
// would interleave and depend on the other trainings' timing.  A training therefore seeds it and
// draws its initial weights under this lock, and takes a copy of it (the state those draws left)
// for its augmentation noise: the same numbers one training alone in the process draws.
std::mutex& DefaultGeneratorMutex() {
  static std::mutex m;
  return m;
}

// Number of stride-2 stages that take input_px down to the 4×4 map of the head.
int StageCount(int input_px) {
  int n = 0;
  for (int s = input_px; s > 4; s /= 2) ++n;
  return n;
}

// conv3×3 (no bias: the normalisation has its own) → GroupNorm → ReLU, appended to a flat
// Sequential (LibTorch's Sequential cannot nest another Sequential).  GroupNorm, not BatchNorm:
// the inputs are mostly black windows, and BatchNorm's running statistics made the validation
// loss jump by 3x between epochs (measured); GroupNorm also makes an image's output independent
// of the batch it is in.
void AddConvBlock(torch::nn::Sequential& seq, int in_ch, int out_ch, int stride) {
  seq->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(in_ch, out_ch, 3).stride(stride).padding(1).bias(false)));
  seq->push_back(torch::nn::GroupNorm(torch::nn::GroupNormOptions(std::max(1, out_ch / 8), out_ch)));
  seq->push_back(torch::nn::ReLU());
}

// The network (docs/perception.md "Architecture"): per stage k a stride-2 block to
// c·2^min(k,3) channels and a stride-1 block, until the map is 4×4; then the flattened map
// (which keeps where things are, unlike global pooling) → FC(hidden) → ReLU → FC(9).
struct NetImpl : torch::nn::Module {
  explicit NetImpl(const PoseNetOptions& o) {
    torch::nn::Sequential f;
    int ch = 1;
    const int stages = StageCount(o.input_px);
    for (int k = 0; k < stages; ++k) {
      const int out = o.base_channels << std::min(k, 3);
      AddConvBlock(f, ch, out, 2);
      AddConvBlock(f, out, out, 1);
      ch = out;
    }
    features = register_module("features", f);
    torch::nn::Sequential h;
    h->push_back(torch::nn::Flatten());
    h->push_back(torch::nn::Linear(ch * 16, o.hidden_units));
    h->push_back(torch::nn::ReLU());
    h->push_back(torch::nn::Linear(o.hidden_units, kOutputs));
    head = register_module("head", h);
  }
  torch::Tensor forward(const torch::Tensor& x) { return head->forward(features->forward(x)); }

  torch::nn::Sequential features{nullptr};
  torch::nn::Sequential head{nullptr};
};
TORCH_MODULE(Net);

// (P3) batched Gram–Schmidt of the 6-D representation: [B, 6] → [B, 3, 3] with columns b1 b2 b3.
torch::Tensor GramSchmidt(const torch::Tensor& a) {
  const auto a1 = a.slice(1, 0, 3), a2 = a.slice(1, 3, 6);
  const auto b1 = a1 / a1.norm(2, 1, true).clamp_min(1e-8);
  auto b2 = a2 - (b1 * a2).sum(1, true) * b1;
  b2 = b2 / b2.norm(2, 1, true).clamp_min(1e-8);
  const auto b3 = torch::cross(b1, b2, 1);
  return torch::stack({b1, b2, b3}, 2);
}

// The identity's 6-D representation [e1; e2], which the network's rotation output is added to.
torch::Tensor IdentitySixD() { return torch::tensor({1.f, 0.f, 0.f, 0.f, 1.f, 0.f}).view({1, 6}); }

// Fixed little-endian binary header fields (x86-64 only, as the rest of the toolchain).
template <typename T>
void Put(std::string& out, const T& v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
bool Get(const std::string& in, size_t* pos, T* v) {
  if (*pos + sizeof(T) > in.size()) return false;
  std::memcpy(v, in.data() + *pos, sizeof(T));
  *pos += sizeof(T);
  return true;
}

void ShuffleInPlace(std::vector<std::int64_t>& v, std::mt19937_64& rng) {
  // Own Fisher–Yates: std::shuffle's draw sequence is implementation-defined, and the same seed
  // must give the same split and batches with any standard library.
  for (size_t i = v.size(); i > 1; --i) {
    const size_t j = static_cast<size_t>(rng() % i);
    std::swap(v[i - 1], v[j]);
  }
}

}  // namespace

void SelectKernels(bool portable) { ChooseKernels(portable, true); }

std::string KernelsInEffect() {
  KernelChoice& k = Kernels();
  std::lock_guard<std::mutex> lock(k.mutex);
  return k.in_effect;
}

std::optional<std::string> PoseNetOptions::Validate() const {
  if (input_px < 8 || input_px > 512 || (input_px & (input_px - 1)) != 0)
    return "PoseNetOptions::input_px = " + std::to_string(input_px) + ". Violated: input_px is a power of 2 in 8..512";
  if (base_channels < 1 || base_channels > 256)
    return "PoseNetOptions::base_channels = " + std::to_string(base_channels) + ". Violated: 1 <= base_channels <= 256";
  if (crop_px != 0 && (crop_px < input_px || crop_px > 4096))
    return "PoseNetOptions::crop_px = " + std::to_string(crop_px) + ". Violated: crop_px = 0 or input_px <= crop_px <= 4096";
  if (hidden_units < 1 || hidden_units > 8192)
    return "PoseNetOptions::hidden_units = " + std::to_string(hidden_units) + ". Violated: 1 <= hidden_units <= 8192";
  return std::nullopt;
}

TrainOptions TrainOptions::FromConfig(const TrainConfig& tc) {
  return {.epochs = tc.epochs,
          .batch = tc.batch,
          .learning_rate = tc.learning_rate,
          .val_fraction = tc.val_fraction,
          .patience = tc.patience,
          .threads = tc.threads,
          .shards = tc.shards,
          .portable_kernels = tc.portable_kernels,
          .sensor = {},
          .max_seconds = 60.0 * tc.max_minutes,
          .on_epoch = {}};
}

std::optional<std::string> TrainOptions::Validate() const {
  auto bad = [](const std::string& field, double v, const std::string& rule) {
    std::ostringstream s;
    s << "TrainOptions::" << field << " = " << v << ". Violated: " << rule;
    return s.str();
  };
  if (epochs < 1) return bad("epochs", epochs, "epochs >= 1");
  if (batch < 2) return bad("batch", batch, "batch >= 2");
  if (!(learning_rate > 0.0 && learning_rate < 1.0)) return bad("learning_rate", learning_rate, "0 < learning_rate < 1");
  if (!(final_learning_rate_fraction >= 0.0 && final_learning_rate_fraction <= 1.0))
    return bad("final_learning_rate_fraction", final_learning_rate_fraction, "0 <= final_learning_rate_fraction <= 1");
  if (!(weight_decay >= 0.0 && weight_decay < 1.0)) return bad("weight_decay", weight_decay, "0 <= weight_decay < 1");
  if (!(rotation_weight > 0.0 && std::isfinite(rotation_weight)))
    return bad("rotation_weight", rotation_weight, "rotation_weight > 0");
  if (!(val_fraction > 0.0 && val_fraction < 0.9)) return bad("val_fraction", val_fraction, "0 < val_fraction < 0.9");
  if (patience < 1) return bad("patience", patience, "patience >= 1");
  if (threads < 1 || threads > 256) return bad("threads", threads, "1 <= threads <= 256");
  if (shards < 1 || shards > batch) return bad("shards", shards, "1 <= shards <= batch");
  if (!(gain_jitter >= 0.0 && gain_jitter < 1.0)) return bad("gain_jitter", gain_jitter, "0 <= gain_jitter < 1");
  if (!(extra_noise_fraction >= 0.0 && extra_noise_fraction <= 10.0))
    return bad("extra_noise_fraction", extra_noise_fraction, "0 <= extra_noise_fraction <= 10");
  if (!(max_seconds >= 0.0)) return bad("max_seconds", max_seconds, "max_seconds >= 0");
  if (auto e = sensor.Validate()) return "TrainOptions::sensor: " + *e;
  return std::nullopt;
}

Mat3 RotationFromSixD(const Vec6d& a) {
  const Vec3 a1 = a.head<3>(), a2 = a.tail<3>();
  const double n1 = a1.norm();
  if (!(n1 > 1e-12)) throw std::invalid_argument("RotationFromSixD: the first column has zero norm");
  const Vec3 b1 = a1 / n1;
  const Vec3 c2 = a2 - b1.dot(a2) * b1;
  if (!(c2.norm() > 1e-9 * std::max(1.0, a2.norm())))
    throw std::invalid_argument("RotationFromSixD: the two columns are parallel");
  const Vec3 b2 = c2.normalized();
  Mat3 r;
  r.col(0) = b1;
  r.col(1) = b2;
  r.col(2) = b1.cross(b2);
  return r;
}

Vec6d SixDFromRotation(const Mat3& dcm) {
  Vec6d a;
  a << dcm.col(0), dcm.col(1);
  return a;
}

Mat3 LineOfSightDcm(const Vec3& r_TB_C) {
  const double n = r_TB_C.norm();
  if (!(n > 0.0) || !(r_TB_C.x() > -0.999 * n))
    throw std::invalid_argument("LineOfSightDcm: r_TB_C must be non-zero and not opposite to the boresight +x_C");
  // Rotation taking x_C onto d = r/|r| about the axis x_C × d: R = I + [v×] + [v×]²/(1 + c), v = x_C × d, c = x_C·d.
  const Vec3 d = r_TB_C / n;
  const Vec3 v = Vec3::UnitX().cross(d);
  const Mat3 k = Skew(v);
  return Mat3::Identity() + k + k * k / (1.0 + d.x());
}

double RotationAngleBetween(const Mat3& dcm_a, const Mat3& dcm_b) {
  const double c = std::clamp(0.5 * ((dcm_a.transpose() * dcm_b).trace() - 1.0), -1.0, 1.0);
  // acos loses precision near 0; use the antisymmetric part there (sin θ = |Unskew(R)|).
  const Mat3 r = dcm_a.transpose() * dcm_b;
  const double s = Unskew(r).norm();
  return std::atan2(s, c);
}

namespace {

// The training data as tensors: the inputs in DN (augmentation acts on DN), the targets (P1) and
// (P3), the validation split standardised, and the batch schedule.
struct TrainingSet {
  torch::Tensor dn_all;                 // [N, 1, S, S] network inputs [DN]
  torch::Tensor target_t;               // [N, 3] (P1) standardised residuals of the window prior
  torch::Tensor rrel_t;                 // [N, 3, 3] (P3) R_rel = R_refᵀ dcm_LT
  torch::Tensor x_val, t_val, r_val;    // the validation split (standardised inputs, targets)
  std::vector<std::int64_t> train_idx;  // the training split, shuffled every epoch
  int n_val = 0;
  int batch = 0;
  int steps_per_epoch = 0;  // the last partial batch is dropped: every step averages `batch` images
  std::int64_t total_steps = 0;
};

// Sensor-model augmentation on the area-averaged gray DN (docs/perception.md "Augmentation"):
// one exposure gain per image, then extra zero-mean noise whose variance is a fraction of the
// sensor's own Poisson + read variance at that level, divided by the `samples` = 3·kx·ky
// independent channel samples averaged into one input pixel.
struct SensorAugmentation {
  at::Generator& gen;  // this training's noise (DefaultGeneratorMutex)
  const TrainOptions& o;
  double dn_per_e;
  double samples;
  torch::Tensor operator()(torch::Tensor dn) const {
    const auto b = dn.size(0);
    const double lj = std::log1p(o.gain_jitter);
    const auto gain = torch::exp((torch::rand({b, 1, 1, 1}, gen) * 2.0 - 1.0) * lj);
    dn = dn * gain;
    if (o.extra_noise_fraction > 0.0) {
      const auto var = (dn.clamp_min(0.0) * dn_per_e + dn_per_e * dn_per_e * o.sensor.read_noise_e * o.sensor.read_noise_e) *
                       (o.extra_noise_fraction / samples);
      dn = dn + torch::randn(dn.sizes(), gen, dn.options()) * var.sqrt();
    }
    return dn.clamp(0.0, 255.0);
  }
};

// The best validation weights so far (and buffers, if any): what early stopping keeps.
struct BestWeights {
  std::vector<torch::Tensor> state;
  void Take(Net& net) {
    state.clear();
    for (const auto& p : net->parameters()) state.push_back(p.detach().clone());
    for (const auto& b : net->buffers()) state.push_back(b.detach().clone());
  }
  void RestoreInto(Net& net) const {
    torch::NoGradGuard no_grad;
    size_t k = 0;
    for (auto& p : net->parameters()) p.copy_(state[k++]);
    for (auto& b : net->buffers()) b.copy_(state[k++]);
  }
};

// The checks of Train's arguments that need no network: the options, the counts and the split's
// sizes.  Returns the number of validation images.
int CheckTrainingSet(const std::vector<const render::Image*>& images, const std::vector<RelativePose>& labels,
                     const PoseNetOptions& net_options, const TrainOptions& o) {
  if (auto e = net_options.Validate()) throw std::invalid_argument(*e);
  if (auto e = o.Validate()) throw std::invalid_argument(*e);
  if (images.size() != labels.size())
    throw InputError("PoseNet::Train: " + std::to_string(images.size()) + " images but " +
                     std::to_string(labels.size()) + " labels");
  if (images.empty() || images[0] == nullptr) throw InputError("PoseNet::Train: no images");
  const int n_all = static_cast<int>(images.size());
  const int n_val = static_cast<int>(std::lround(o.val_fraction * n_all));
  const int n_train = n_all - n_val;
  if (n_val < 2 || n_train < 2)
    throw InputError("PoseNet::Train: " + std::to_string(n_all) + " images give " + std::to_string(n_train) +
                     " training and " + std::to_string(n_val) +
                     " validation images; need at least 2 of each (more images or another val_fraction)");
  return n_val;
}

// Every image present, every label a pose in front of the camera with a proper rotation.
void CheckLabels(const std::vector<const render::Image*>& images, const std::vector<RelativePose>& labels) {
  for (size_t i = 0; i < images.size(); ++i) {
    if (images[i] == nullptr) throw InputError("PoseNet::Train: images[" + std::to_string(i) + "] is null");
    const RelativePose& l = labels[i];
    if (!(l.r_TB_C.x() > 0.0) || !l.r_TB_C.allFinite())
      throw InputError("PoseNet::Train: labels[" + std::to_string(i) + "].r_TB_C has x_C = " +
                       std::to_string(l.r_TB_C.x()) + " m; the target must be in front of the camera (x_C > 0)");
    const double orth = (l.dcm_CT.transpose() * l.dcm_CT - Mat3::Identity()).norm();
    if (!(orth < 1e-6) || !(l.dcm_CT.determinant() > 0.0))
      throw InputError("PoseNet::Train: labels[" + std::to_string(i) + "].dcm_CT is not a proper rotation (|R^T R - I| = " +
                       std::to_string(orth) + ")");
  }
}

}  // namespace

// Everything a trained network is: the module and the normalisation (P1)–(P3) it was trained with.
struct PoseNet::Impl {
  PoseNetOptions opt;
  int width_px = 0, height_px = 0;   // image size the model accepts
  double pixel_mean = 0.0, pixel_std = 1.0;       // (P0) input standardisation [DN]
  // (P1) the window prior: targets ≈ window_prior · [c_u, c_v, 1]ᵀ (an affine fit on the training
  // split: the pinhole projection makes the direction nearly linear in where the window sits);
  // the network regresses the residual divided by target_std.  A learnt linear input would need
  // weights of ~10 that Adam reaches only after thousands of steps (measured: direction stalled).
  Mat3 window_prior = Mat3::Zero();
  std::array<double, 3> target_std{1.0, 1.0, 1.0};
  Vec3 WindowPrior(double cu, double cv) const { return window_prior * Vec3(cu, cv, 1.0); }
  double rotation_scale = 1.0;       // (P3) s_R [-]
  Mat3 dcm_ref = Mat3::Identity();   // (P2) R_ref: the training set's mean dcm_LT projected on SO(3)
  int inference_threads = 1;
  Net net{nullptr};

  // Side of the window the network looks at (full-resolution pixels), per axis.
  int WindowWidth() const { return opt.crop_px > 0 ? opt.crop_px : width_px; }
  int WindowHeight() const { return opt.crop_px > 0 ? opt.crop_px : height_px; }

  // (P0) the network input of images[begin, end): the window (the crop_px × crop_px square centred
  // on the target's intensity centroid, or the whole image), gray = mean of R, G, B, area-averaged
  // over kx × ky blocks → pixels [N, 1, S, S] in DN; and the window centre in the image,
  // normalised to [−1, 1] by the image half-size → [N, 2] (the head's direct input).
  struct Inputs {
    torch::Tensor pixels, window_centre;
  };
  Inputs Prepare(const std::vector<const render::Image*>& images, size_t begin, size_t end) const {
    const int s = opt.input_px, ww = WindowWidth(), wh = WindowHeight(), kx = ww / s, ky = wh / s;
    const float inv = 1.0f / static_cast<float>(3 * kx * ky);
    const auto n_img = static_cast<std::int64_t>(end - begin);
    Inputs in{torch::empty({n_img, 1, s, s}, torch::kFloat32), torch::zeros({n_img, 2}, torch::kFloat32)};
    float* dst = in.pixels.data_ptr<float>();
    float* centre = in.window_centre.data_ptr<float>();
    std::vector<float> row(static_cast<size_t>(s));
    for (size_t n = begin; n < end; ++n) {
      const render::Image& img = *images[n];
      if (img.width != width_px || img.height != height_px ||
          img.data.size() != static_cast<size_t>(3) * width_px * height_px)
        throw InputError("PoseNet: image " + std::to_string(n) + " is " + std::to_string(img.width) + "x" +
                         std::to_string(img.height) + " px, the model takes " + std::to_string(width_px) + "x" +
                         std::to_string(height_px) + " px");
      int u0 = 0, v0 = 0;
      if (opt.crop_px > 0) {
        // Centroid of the gray level above kCropThresholdDn (pixel centres at i + 1/2); an empty
        // image keeps the window at the image centre.
        double sw = 0.0, su = 0.0, sv = 0.0;
        for (int v = 0; v < height_px; ++v) {
          const std::uint8_t* p = img.data.data() + 3 * static_cast<size_t>(v) * width_px;
          for (int u = 0; u < width_px; ++u, p += 3) {
            const double w = std::max(0.0, (p[0] + p[1] + p[2]) / 3.0 - kCropThresholdDn);
            sw += w;
            su += w * (u + 0.5);
            sv += w * (v + 0.5);
          }
        }
        const double uc = sw > 0.0 ? su / sw : 0.5 * width_px, vc = sw > 0.0 ? sv / sw : 0.5 * height_px;
        u0 = std::clamp(static_cast<int>(std::lround(uc - 0.5 * ww)), 0, width_px - ww);
        v0 = std::clamp(static_cast<int>(std::lround(vc - 0.5 * wh)), 0, height_px - wh);
      }
      *centre++ = static_cast<float>((u0 + 0.5 * ww - 0.5 * width_px) / (0.5 * width_px));
      *centre++ = static_cast<float>((v0 + 0.5 * wh - 0.5 * height_px) / (0.5 * height_px));
      for (int j = 0; j < s; ++j) {
        std::fill(row.begin(), row.end(), 0.0f);
        for (int dv = 0; dv < ky; ++dv) {
          const std::uint8_t* src = img.data.data() + 3 * (static_cast<size_t>(v0 + j * ky + dv) * width_px + u0);
          for (int i = 0; i < s; ++i) {
            unsigned acc = 0;
            for (int du = 0; du < 3 * kx; ++du) acc += src[3 * i * kx + du];
            row[i] += static_cast<float>(acc);
          }
        }
        for (int i = 0; i < s; ++i) *dst++ = row[i] * inv;
      }
    }
    return in;
  }

  // The window must fit the image and be an integer multiple of the network input.
  std::optional<std::string> CheckImageSize() const {
    const std::string size = std::to_string(width_px) + "x" + std::to_string(height_px) + " px";
    if (opt.crop_px > 0 && (opt.crop_px > width_px || opt.crop_px > height_px))
      return "PoseNetOptions::crop_px = " + std::to_string(opt.crop_px) + " exceeds the images' " + size;
    if (WindowWidth() % opt.input_px != 0 || WindowHeight() % opt.input_px != 0)
      return "the window of " + std::to_string(WindowWidth()) + "x" + std::to_string(WindowHeight()) +
             " px (images " + size + ") is not an integer multiple of PoseNetOptions::input_px = " +
             std::to_string(opt.input_px);
    return std::nullopt;
  }

  torch::Tensor Standardise(const torch::Tensor& dn) const {
    return (dn - static_cast<float>(pixel_mean)) * static_cast<float>(1.0 / pixel_std);
  }

  // (P1) inverse + (P2): one row of network output → the pose.
  RelativePose Decode(const float* o, const float* window_centre) const {
    RelativePose p;
    Vec3 t = WindowPrior(window_centre[0], window_centre[1]);
    for (int k = 0; k < 3; ++k) t[k] += target_std[k] * o[k];
    const Vec3 dir = Vec3(1.0, t[0], t[1]).normalized();
    p.r_TB_C = std::exp(t[2]) * dir;
    Vec6d a;
    for (int k = 0; k < 6; ++k) a[k] = (k == 0 || k == 4 ? 1.0 : 0.0) + rotation_scale * o[3 + k];
    p.dcm_CT = LineOfSightDcm(p.r_TB_C) * dcm_ref * RotationFromSixD(a);  // (P2)
    return p;
  }

  // The network's rotation output → R_rel = GS([e1; e2] + s_R · out)   (P3).
  torch::Tensor RelativeRotation(const torch::Tensor& out) const {
    return GramSchmidt(IdentitySixD() + static_cast<float>(rotation_scale) * out.slice(1, 3, 9));
  }

  // The steps of Train (defined after it): the normalisation (P1)–(P2) fitted on the training
  // split, the initial weights, the loss (L) and one epoch.
  std::vector<Vec3> FitPositionTargets(const std::vector<RelativePose>& labels, const torch::Tensor& window_centre,
                                       const std::vector<std::int64_t>& train_idx);
  std::vector<Mat3> FitRotationReference(const std::vector<RelativePose>& labels,
                                         const std::vector<std::int64_t>& train_idx);
  void FitPixelStandardisation(const torch::Tensor& dn_all, const std::vector<std::int64_t>& train_idx);
  at::Generator InitialiseNet(std::uint64_t seed);
  torch::Tensor PositionTerm(const torch::Tensor& out, const torch::Tensor& t) const;
  torch::Tensor RotationTerm(const torch::Tensor& out, const torch::Tensor& r) const;
  torch::Tensor LossTerms(const torch::Tensor& out, const torch::Tensor& t, const torch::Tensor& r,
                          const TrainOptions& o) const;
  double TrainEpoch(TrainingSet& d, const TrainOptions& o, std::mt19937_64& rng, torch::optim::AdamW& optimizer,
                    const SensorAugmentation& augment, Team& team, std::int64_t& step, double* lr_epoch);
  void Validate(const TrainingSet& d, const TrainOptions& o, Team& team, EpochStats& st);

  std::string Header(std::uint64_t payload_size, std::uint64_t checksum) const {
    std::string h(kMagic, sizeof(kMagic));
    Put(h, PoseNet::kFormatVersion);
    for (std::int32_t v : {width_px, height_px, opt.input_px, opt.crop_px, opt.base_channels, opt.hidden_units})
      Put(h, v);
    Put(h, pixel_mean);
    Put(h, pixel_std);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Put(h, window_prior(r, c));
    for (double v : target_std) Put(h, v);
    Put(h, rotation_scale);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Put(h, dcm_ref(r, c));
    Put(h, payload_size);
    Put(h, checksum);
    return h;
  }
};

PoseNet::PoseNet(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PoseNet::PoseNet(PoseNet&&) noexcept = default;
PoseNet& PoseNet::operator=(PoseNet&&) noexcept = default;
PoseNet::~PoseNet() = default;

const PoseNetOptions& PoseNet::options() const { return impl_->opt; }
int PoseNet::image_width_px() const { return impl_->width_px; }
int PoseNet::image_height_px() const { return impl_->height_px; }
void PoseNet::set_inference_threads(int threads) {
  if (threads < 1 || threads > 256)
    throw std::invalid_argument("PoseNet::set_inference_threads(" + std::to_string(threads) +
                                "). Violated: 1 <= threads <= 256");
  impl_->inference_threads = threads;
}

PoseNet PoseNet::Train(const std::vector<const render::Image*>& images, const std::vector<RelativePose>& labels,
                       const PoseNetOptions& net_options, const TrainOptions& o, std::vector<EpochStats>* curve) {
  const int n_val = CheckTrainingSet(images, labels, net_options, o);
  const int n_all = static_cast<int>(images.size());
  const int n_train = n_all - n_val;

  auto impl = std::make_unique<Impl>();
  impl->opt = net_options;
  impl->width_px = images[0]->width;
  impl->height_px = images[0]->height;
  const int s = net_options.input_px;
  if (auto e = impl->CheckImageSize()) throw InputError("PoseNet::Train: " + *e);
  CheckLabels(images, labels);

  SelectKernels(o.portable_kernels);
  std::mt19937_64 rng(o.seed);

  // Split: one seeded permutation, the first n_val images validate.
  std::vector<std::int64_t> order(n_all);
  for (int i = 0; i < n_all; ++i) order[i] = i;
  ShuffleInPlace(order, rng);
  TrainingSet d;
  d.train_idx.assign(order.begin() + n_val, order.end());
  const std::vector<std::int64_t> val_idx(order.begin(), order.begin() + n_val);

  // Inputs in DN (augmentation acts on DN) and the window centres.
  const auto inputs = impl->Prepare(images, 0, images.size());
  d.dn_all = inputs.pixels;
  const std::vector<Vec3> residuals = impl->FitPositionTargets(labels, inputs.window_centre, d.train_idx);
  const std::vector<Mat3> dcm_LT = impl->FitRotationReference(labels, d.train_idx);
  impl->FitPixelStandardisation(d.dn_all, d.train_idx);
  d.target_t = torch::empty({n_all, 3}, torch::kFloat32);
  d.rrel_t = torch::empty({n_all, 3, 3}, torch::kFloat32);
  {
    auto ta = d.target_t.accessor<float, 2>();
    auto ra = d.rrel_t.accessor<float, 3>();
    for (int i = 0; i < n_all; ++i) {
      for (int k = 0; k < 3; ++k) ta[i][k] = static_cast<float>(residuals[i][k] / impl->target_std[k]);
      const Mat3 rrel = impl->dcm_ref.transpose() * dcm_LT[i];
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) ra[i][r][c] = static_cast<float>(rrel(r, c));
    }
  }
  const auto val_sel = torch::tensor(val_idx, torch::kInt64);
  d.x_val = impl->Standardise(d.dn_all.index_select(0, val_sel));
  d.t_val = d.target_t.index_select(0, val_sel);
  d.r_val = d.rrel_t.index_select(0, val_sel);
  d.n_val = n_val;

  at::Generator noise_gen = impl->InitialiseNet(o.seed);
  Net& net = impl->net;
  torch::optim::AdamW optimizer(net->parameters(), torch::optim::AdamWOptions(o.learning_rate).weight_decay(o.weight_decay));
  const double dn_per_e = 255.0 / o.sensor.full_well_e;
  const SensorAugmentation augment{noise_gen, o, dn_per_e,
                                   3.0 * (impl->WindowWidth() / s) * (impl->WindowHeight() / s)};

  d.batch = std::min(o.batch, n_train);
  d.steps_per_epoch = n_train / d.batch;
  d.total_steps = static_cast<std::int64_t>(d.steps_per_epoch) * o.epochs;
  std::int64_t step = 0;
  double best_val = std::numeric_limits<double>::infinity();
  BestWeights best;
  int since_best = 0;
  const auto t_start = std::chrono::steady_clock::now();
  // No more members than the largest round has tasks: the shards, the step beside the next
  // batch (2), the validation chunks.
  const int validation_chunks = (d.n_val + kValidationChunk - 1) / kValidationChunk;
  Team team(std::min(o.threads, std::max({std::min(o.shards, d.batch), 2, validation_chunks})));

  for (int epoch = 1; epoch <= o.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    EpochStats st;
    st.epoch = epoch;
    st.train_loss = impl->TrainEpoch(d, o, rng, optimizer, augment, team, step, &st.learning_rate);
    impl->Validate(d, o, team, st);
    st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!std::isfinite(st.train_loss))
      throw RunError("PoseNet::Train: the training loss became " + std::to_string(st.train_loss) + " in epoch " +
                     std::to_string(epoch) + " (lower TrainOptions::learning_rate)");
    if (st.val_loss < best_val) {
      best_val = st.val_loss;
      st.best = true;
      since_best = 0;
      best.Take(net);
    } else {
      ++since_best;
    }
    if (curve) curve->push_back(st);
    if (o.on_epoch) o.on_epoch(st);
    if (since_best >= o.patience) break;
    if (o.max_seconds > 0.0 &&
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count() > o.max_seconds)
      break;
  }
  // Early stopping keeps the best validation weights (and buffers, if any).
  best.RestoreInto(net);
  net->eval();
  return PoseNet(std::move(impl));
}

// (P1) targets, the window prior fitted on the training split only, and the residuals'
// standardisation.  Least squares with the minimum-norm solution, so that a constant window
// centre (crop_px = 0) reduces the prior to the training mean.  Returns every image's residual.
std::vector<Vec3> PoseNet::Impl::FitPositionTargets(const std::vector<RelativePose>& labels,
                                                    const torch::Tensor& window_centre,
                                                    const std::vector<std::int64_t>& train_idx) {
  const int n_all = static_cast<int>(labels.size());
  const int n_train = static_cast<int>(train_idx.size());
  const auto centre = window_centre.accessor<float, 2>();
  std::vector<Vec3> targets(n_all);
  for (int i = 0; i < n_all; ++i) {
    const Vec3& r = labels[i].r_TB_C;
    targets[i] = Vec3(r.y() / r.x(), r.z() / r.x(), std::log(r.norm()));
  }
  {
    Eigen::MatrixXd x(n_train, 3), y(n_train, 3);
    for (int k = 0; k < n_train; ++k) {
      const auto i = train_idx[k];
      x.row(k) << centre[i][0], centre[i][1], 1.0;
      y.row(k) = targets[i].transpose();
    }
    window_prior = x.completeOrthogonalDecomposition().solve(y).transpose();
  }
  std::vector<Vec3> residuals(n_all);
  for (int i = 0; i < n_all; ++i) residuals[i] = targets[i] - WindowPrior(centre[i][0], centre[i][1]);
  for (int k = 0; k < 3; ++k) {
    double m2 = 0.0;
    for (auto i : train_idx) m2 += residuals[i][k] * residuals[i][k];
    // The floor is the resolution worth learning (kTargetStdFloor): a target that is (nearly)
    // constant in the data set must not be blown up to unit variance, where its unlearnable
    // jitter (the range varies by centimetres along the nominal) would dominate the loss.
    target_std[k] = std::max(std::sqrt(m2 / n_train), kTargetStdFloor[k]);
  }
  return residuals;
}

// (P2) the attitude is learnt relative to the line of sight (what the target's appearance
// shows): R_ref is the training split's mean dcm_LT projected on SO(3), s_R the RMS angle to it.
// Returns every image's dcm_LT.
std::vector<Mat3> PoseNet::Impl::FitRotationReference(const std::vector<RelativePose>& labels,
                                                      const std::vector<std::int64_t>& train_idx) {
  const int n_all = static_cast<int>(labels.size());
  const int n_train = static_cast<int>(train_idx.size());
  Mat3 dcm_sum = Mat3::Zero();
  std::vector<Mat3> dcm_LT(n_all);
  for (int i = 0; i < n_all; ++i) dcm_LT[i] = LineOfSightDcm(labels[i].r_TB_C).transpose() * labels[i].dcm_CT;
  for (auto i : train_idx) dcm_sum += dcm_LT[i];
  {
    Eigen::JacobiSVD<Mat3> svd(dcm_sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Mat3 d = Mat3::Identity();
    d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() > 0 ? 1.0 : -1.0;
    dcm_ref = svd.matrixU() * d * svd.matrixV().transpose();
  }
  double angle2 = 0.0;
  for (auto i : train_idx) {
    const double a = RotationAngleBetween(dcm_ref, dcm_LT[i]);
    angle2 += a * a;
  }
  rotation_scale = std::max(std::sqrt(angle2 / n_train), 1e-3);
  return dcm_LT;
}

// (P0) the input standardisation: the training split's pixel mean and standard deviation [DN].
void PoseNet::Impl::FitPixelStandardisation(const torch::Tensor& dn_all, const std::vector<std::int64_t>& train_idx) {
  auto tr = dn_all.index_select(0, torch::tensor(train_idx, torch::kInt64));
  pixel_mean = tr.mean().item<double>();
  pixel_std = std::max(tr.std().item<double>(), 1e-3);
}

// The initial weights, and this training's augmentation noise (DefaultGeneratorMutex).  A fresh
// generator given the default one's state rather than Generator::clone(): LibTorch 1.13's
// GeneratorImpl::clone hands back an object whose weak count was never set, so it is never freed
// (LeakSanitizer reports it); the state holds all a clone copies (the Mersenne Twister and both
// cached normal samples).
at::Generator PoseNet::Impl::InitialiseNet(std::uint64_t seed) {
  at::Generator noise_gen = at::make_generator<at::CPUGeneratorImpl>();
  std::lock_guard<std::mutex> lock(DefaultGeneratorMutex());
  torch::manual_seed(seed);
  net = Net(opt);  // the initial weights
  at::Generator default_gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> gen_lock(default_gen.mutex());
  noise_gen.set_state(default_gen.get_state());
  return noise_gen;
}

// (L) loss per image: |t̂ − t|²/3 + w_R |R̂_rel − R_rel|_F² / (2 s_R²) (LossTerms); the position
// term ...
torch::Tensor PoseNet::Impl::PositionTerm(const torch::Tensor& out, const torch::Tensor& t) const {
  return (out.slice(1, 0, 3) - t).pow(2).sum(1) / 3.0;
}

// ... and the attitude term before w_R.
torch::Tensor PoseNet::Impl::RotationTerm(const torch::Tensor& out, const torch::Tensor& r) const {
  const double rot_norm = 1.0 / (2.0 * rotation_scale * rotation_scale);
  return (RelativeRotation(out) - r).pow(2).sum({1, 2}) * rot_norm;
}

torch::Tensor PoseNet::Impl::LossTerms(const torch::Tensor& out, const torch::Tensor& t, const torch::Tensor& r,
                                       const TrainOptions& o) const {
  return PositionTerm(out, t) + o.rotation_weight * RotationTerm(out, r);
}

// One epoch of AdamW steps over the reshuffled training split, the learning rate decaying per
// step on a cosine from learning_rate to final_learning_rate_fraction·learning_rate.  Returns the
// mean training loss; *lr_epoch is the epoch's first rate.
//
// Per step two rounds on the team: the batch's shards, then the gradient sum and AdamW step on
// one member beside the next batch's selection and augmentation on another (the next batch does
// not depend on the weights, and its augmentation draws follow the previous batch's in the same
// single sequence as when each batch was drawn just before its step).  The numbers are those of
// the one-thread loop: every operation is the same, on one LibTorch thread, in the same order
// per tensor.
double PoseNet::Impl::TrainEpoch(TrainingSet& d, const TrainOptions& o, std::mt19937_64& rng,
                                 torch::optim::AdamW& optimizer, const SensorAugmentation& augment, Team& team,
                                 std::int64_t& step, double* lr_epoch) {
  net->train();
  ShuffleInPlace(d.train_idx, rng);
  const std::vector<torch::Tensor> params = net->parameters();
  const int shards = std::min(o.shards, d.batch);
  struct Batch {
    torch::Tensor x, t, r;  // standardised (augmented) inputs, position and rotation targets
  };
  auto draw = [&](int bi) {
    const std::vector<std::int64_t> ids(d.train_idx.begin() + bi * d.batch, d.train_idx.begin() + (bi + 1) * d.batch);
    const auto sel = torch::tensor(ids, torch::kInt64);
    auto dn = d.dn_all.index_select(0, sel);
    if (o.augment) dn = augment(dn);  // the whole batch's draws, in one order
    return Batch{Standardise(dn), d.target_t.index_select(0, sel), d.rrel_t.index_select(0, sel)};
  };
  double loss_sum = 0.0;
  *lr_epoch = 0.0;
  Batch batch = draw(0);
  for (int bi = 0; bi < d.steps_per_epoch; ++bi, ++step) {
    const double progress = d.total_steps > 1 ? static_cast<double>(step) / (d.total_steps - 1) : 1.0;
    const double lr = o.learning_rate * (o.final_learning_rate_fraction +
                                         (1.0 - o.final_learning_rate_fraction) * 0.5 * (1.0 + std::cos(kPi * progress)));
    if (bi == 0) *lr_epoch = lr;
    for (auto& g : optimizer.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
    // (L) the batch mean as the sum of the shards' sums / batch: shard k holds the images
    // [k·B/K, (k+1)·B/K) and computes its gradient on one worker; the gradients are summed in
    // shard order, whichever worker computed each.
    std::vector<std::vector<torch::Tensor>> grads(shards);
    std::vector<double> shard_loss(shards);
    team.Run(shards, [&](int k) {
      const std::int64_t b0 = k * std::int64_t{d.batch} / shards, b1 = (k + 1) * std::int64_t{d.batch} / shards;
      const auto out = net->forward(batch.x.slice(0, b0, b1));
      const auto loss =
          LossTerms(out, batch.t.slice(0, b0, b1), batch.r.slice(0, b0, b1), o).sum() / static_cast<double>(d.batch);
      grads[k] = torch::autograd::grad({loss}, params);
      shard_loss[k] = loss.item<double>();
    });
    const bool more = bi + 1 < d.steps_per_epoch;
    Batch next;
    team.Run(more ? 2 : 1, [&](int task) {
      if (task == 1) {
        next = draw(bi + 1);
        return;
      }
      torch::NoGradGuard no_grad;
      for (size_t i = 0; i < params.size(); ++i) {
        torch::Tensor g = grads[0][i];
        for (int k = 1; k < shards; ++k) g = g + grads[k][i];
        params[i].mutable_grad() = g;
      }
      optimizer.step();
    });
    batch = std::move(next);
    for (double l : shard_loss) loss_sum += l;
  }
  return loss_sum / d.steps_per_epoch;
}

// The loss on the validation split (no augmentation, batches of 256): st's validation fields.
void PoseNet::Impl::Validate(const TrainingSet& d, const TrainOptions& o, Team& team, EpochStats& st) {
  net->eval();
  // Chunks of kValidationChunk on the workers, their sums added in chunk order.
  const int chunks = (d.n_val + kValidationChunk - 1) / kValidationChunk;
  std::vector<double> pos(chunks), rot(chunks);
  team.Run(chunks, [&](int c) {
    torch::NoGradGuard no_grad;
    const int b0 = c * kValidationChunk, b1 = std::min(d.n_val, b0 + kValidationChunk);
    const auto out = net->forward(d.x_val.slice(0, b0, b1));
    pos[c] = PositionTerm(out, d.t_val.slice(0, b0, b1)).sum().item<double>();
    rot[c] = RotationTerm(out, d.r_val.slice(0, b0, b1)).sum().item<double>();
  });
  double val_pos = 0.0, val_rot = 0.0;
  for (int c = 0; c < chunks; ++c) {
    val_pos += pos[c];
    val_rot += rot[c];
  }
  st.val_position_loss = val_pos / d.n_val;
  st.val_rotation_loss = val_rot / d.n_val;
  st.val_loss = st.val_position_loss + o.rotation_weight * st.val_rotation_loss;
}

std::vector<RelativePose> PoseNet::Predict(const std::vector<const render::Image*>& images) const {
  EnsureKernels();
  // The caller may be a worker of its own (the vision loop's): one LibTorch thread there too, so
  // that oneDNN does not start a second OpenMP team per worker on the cores the workers share.
  OneTorchThreadHere();
  for (size_t i = 0; i < images.size(); ++i)
    if (images[i] == nullptr) throw InputError("PoseNet::Predict: images[" + std::to_string(i) + "] is null");
  std::vector<RelativePose> poses(images.size());
  const int chunks = static_cast<int>((images.size() + kInferenceChunk - 1) / kInferenceChunk);
  OnWorkers(chunks, impl_->inference_threads, [&](int k) {
    c10::InferenceMode guard;
    const size_t b0 = static_cast<size_t>(k) * kInferenceChunk, b1 = std::min(images.size(), b0 + kInferenceChunk);
    const auto in = impl_->Prepare(images, b0, b1);
    const auto out = impl_->net->forward(impl_->Standardise(in.pixels)).contiguous();
    const float* o = out.data_ptr<float>();
    const float* c = in.window_centre.data_ptr<float>();
    for (size_t i = b0; i < b1; ++i) poses[i] = impl_->Decode(o + kOutputs * (i - b0), c + 2 * (i - b0));
  });
  return poses;
}

RelativePose PoseNet::Predict(const render::Image& image) const { return Predict({&image}).front(); }

void PoseNet::Save(const std::filesystem::path& path) const {
  std::ostringstream weights;
  torch::serialize::OutputArchive archive;
  impl_->net->save(archive);
  archive.save_to(weights);
  const std::string payload = weights.str();
  WriteFileAtomic(path, impl_->Header(payload.size(), Fnv1a64(payload)) + payload);
}

PoseNet PoseNet::Load(const std::filesystem::path& path, int expected_width_px, int expected_height_px) {
  const std::string bytes = ReadFile(path, "model file");
  const std::string where = "model file '" + path.string() + "'";
  if (bytes.size() < sizeof(kMagic) || std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    throw InputError(where + " is not an RCVS pose-network file (bad magic)");
  size_t pos = sizeof(kMagic);
  auto truncated = [&] { return InputError(where + " is truncated (header incomplete)"); };
  std::uint32_t version = 0;
  if (!Get(bytes, &pos, &version)) throw truncated();
  if (version != kFormatVersion)
    throw InputError(where + " has format version " + std::to_string(version) + "; this build reads version " +
                     std::to_string(kFormatVersion));
  auto impl = std::make_unique<Impl>();
  std::int32_t w = 0, h = 0, in_px = 0, crop = 0, base = 0, hidden = 0;
  bool ok = Get(bytes, &pos, &w) && Get(bytes, &pos, &h) && Get(bytes, &pos, &in_px) && Get(bytes, &pos, &crop) &&
            Get(bytes, &pos, &base) &&
            Get(bytes, &pos, &hidden) && Get(bytes, &pos, &impl->pixel_mean) && Get(bytes, &pos, &impl->pixel_std);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) ok = ok && Get(bytes, &pos, &impl->window_prior(r, c));
  for (auto& v : impl->target_std) ok = ok && Get(bytes, &pos, &v);
  ok = ok && Get(bytes, &pos, &impl->rotation_scale);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) ok = ok && Get(bytes, &pos, &impl->dcm_ref(r, c));
  std::uint64_t payload_size = 0, checksum = 0;
  ok = ok && Get(bytes, &pos, &payload_size) && Get(bytes, &pos, &checksum);
  if (!ok) throw truncated();
  if (w != expected_width_px || h != expected_height_px)
    throw InputError(where + " takes " + std::to_string(w) + "x" + std::to_string(h) + " px images, expected " +
                     std::to_string(expected_width_px) + "x" + std::to_string(expected_height_px) +
                     " px (camera.width_px x camera.height_px)");
  impl->width_px = w;
  impl->height_px = h;
  impl->opt.input_px = in_px;
  impl->opt.crop_px = crop;
  impl->opt.base_channels = base;
  impl->opt.hidden_units = hidden;
  if (auto e = impl->opt.Validate()) throw InputError(where + " has an invalid architecture: " + *e);
  if (auto e = impl->CheckImageSize()) throw InputError(where + ": " + *e);
  if (bytes.size() - pos != payload_size)
    throw InputError(where + " is truncated or has trailing bytes: the header announces " + std::to_string(payload_size) +
                     " weight bytes, the file holds " + std::to_string(bytes.size() - pos));
  const std::string payload = bytes.substr(pos);
  // Files written before the hash's offset basis was corrected (a digit short: 1469598103934665603)
  // carry that checksum; they are read as they are.
  constexpr std::uint64_t kShortBasis = 1469598103934665603ull;
  if (Fnv1a64(payload) != checksum && Fnv1a64(payload, kShortBasis) != checksum)
    throw InputError(where + " is corrupt (weights checksum mismatch)");
  EnsureKernels();
  impl->net = Net(impl->opt);
  try {
    torch::serialize::InputArchive archive;
    archive.load_from(payload.data(), payload.size());
    impl->net->load(archive);
  } catch (const c10::Error& e) {
    std::string msg = e.what_without_backtrace();
    msg = msg.substr(0, msg.find('\n'));
    throw InputError(where + " has unreadable weights: " + msg);
  }
  impl->net->eval();
  return PoseNet(std::move(impl));
}

}  // namespace rcvs::perception
