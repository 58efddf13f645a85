// The pose CNN (docs/perception.md): regresses the target's position and attitude relative
// to the camera from one image.  LibTorch is an implementation detail of pose_net.cc (pimpl):
// this header, and everything that includes it, compiles without torch.
//
// Frames (docs/frames.md): C is the camera frame, equal to the ego body frame B, boresight +x_C,
// image right along −y_C and image down along −z_C (docs/rendering.md); T is the target body frame.
// docs/perception.md states the architecture, the regression targets and their normalisation,
// the loss, the training schedule, the augmentation and the model-file format.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/scenario.h"
#include "core/types.h"
#include "render/image.h"
#include "render/sensor.h"

namespace rcvs::perception {

/// What the CNN estimates: the target's pose in the camera frame.
struct RelativePose {
  Vec3 r_TB_C = Vec3::Zero();       ///< [m] target T relative to the camera (= ego B), camera-frame components
  Mat3 dcm_CT = Mat3::Identity();   ///< [-] DCM: target-frame components → camera-frame components
};

/// Network shape; stored in the model file, so a loaded model rebuilds the same network.
struct PoseNetOptions {
  int input_px = 64;       ///< [px] side of the grayscale network input; the window is area-averaged to it
  int crop_px = 64;        ///< [px] side of the full-resolution window centred on the target's intensity
                           ///<      centroid that the network sees (0: the whole image); crop_px/input_px
                           ///<      must be an integer
  int base_channels = 16;  ///< [-] channels of the first conv block; doubled at every stride-2 block
  int hidden_units = 256;  ///< [-] width of the fully connected layer of the head

  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// One line of the training curve.
struct EpochStats {
  int epoch = 0;               ///< [-] 1-based
  double train_loss = 0.0;     ///< [-] mean loss (docs/perception.md Eq. L) over the epoch's batches
  double val_loss = 0.0;       ///< [-] the same loss on the validation split, no augmentation
  double val_position_loss = 0.0;  ///< [-] its position term (P1)
  double val_rotation_loss = 0.0;  ///< [-] its attitude term (P3), before rotation_weight
  double learning_rate = 0.0;  ///< [-] Adam step size used in this epoch
  double seconds = 0.0;        ///< [s] wall time of the epoch (training + validation)
  bool best = false;           ///< this epoch's weights are the best so far (kept by early stopping)
};

/// The settings [train] has take its defaults (TrainConfig): one place for each.
struct TrainOptions {
  int epochs = TrainConfig{}.epochs;  ///< [-] maximum number of epochs (≈ 4.5 min on 4000 images, docs/perception.md)
  int batch = TrainConfig{}.batch;    ///< [-] images per optimiser step
  double learning_rate = TrainConfig{}.learning_rate;  ///< [-] Adam step size at the start of the cosine schedule
  double final_learning_rate_fraction = 0.02;  ///< [-] the cosine decays to this fraction of learning_rate at `epochs`
  double weight_decay = 1e-4;      ///< [-] AdamW decoupled weight decay
  double rotation_weight = 1.0;    ///< [-] weight of the attitude term of the loss relative to the position term
  double val_fraction = TrainConfig{}.val_fraction;  ///< [-] fraction of the images held out for validation / early stopping
  int patience = TrainConfig{}.patience;  ///< [-] stop after this many epochs without a better validation loss
  std::uint64_t seed = 1;          ///< [-] initial weights, split, shuffling and augmentation
  int threads = TrainConfig{}.threads;  ///< [-] workers computing the gradient shards; the weights do not depend on it
  int shards = TrainConfig{}.shards;    ///< [-] gradient shards per batch, summed in a fixed order (1 <= shards <= batch)
  bool portable_kernels = TrainConfig{}.portable_kernels;  ///< SelectKernels(portable_kernels) before the training
  bool augment = true;             ///< sensor-model augmentation (exposure jitter + extra shot/read noise)
  double gain_jitter = 0.15;       ///< [-] exposure gain drawn log-uniformly in [1/(1+j), 1+j]
  double extra_noise_fraction = 0.5;  ///< [-] extra noise variance as a fraction of the sensor's own (Poisson + read)
  render::SensorModel sensor;      ///< the sensor the images came from (noise model of the augmentation)
  double max_seconds = 0.0;        ///< [s] stop after the epoch that crosses this wall time (0: no limit)
  std::function<void(const EpochStats&)> on_epoch;  ///< called after every epoch (progress bars)

  /// The settings of [train] (train.max_minutes as max_seconds); the rest keep their defaults.
  static TrainOptions FromConfig(const TrainConfig& tc);

  [[nodiscard]] std::optional<std::string> Validate() const;
};

/// The 6-D rotation representation of Zhou et al. [1]: the first two columns a1, a2 of a
/// matrix, mapped to a proper rotation by Gram–Schmidt: b1 = a1/|a1|, b2 = normalise(a2 − (b1·a2) b1),
/// b3 = b1 × b2, R = [b1 b2 b3].  Throws std::invalid_argument if a1, a2 are (nearly) parallel.
Mat3 RotationFromSixD(const Eigen::Matrix<double, 6, 1>& a);
/// The inverse on rotations: the first two columns, stacked.
Eigen::Matrix<double, 6, 1> SixDFromRotation(const Mat3& dcm);

/// dcm_CL of the line-of-sight frame L of a target at r_TB_C: the smallest rotation taking the
/// boresight x_C onto r_TB_C/|r_TB_C| (x_L is the line of sight).  The network learns the
/// allocentric attitude dcm_LT = dcm_CL^T dcm_CT, which is what the target's appearance shows:
/// turning the camera about its centre moves the target in the image but leaves dcm_LT unchanged
/// (to first order), while it changes dcm_CT by the same rotation.  Throws std::invalid_argument
/// for r_TB_C = 0 or (nearly) opposite to +x_C.
Mat3 LineOfSightDcm(const Vec3& r_TB_C);

/// Angle [rad] of the rotation dcm_a^T dcm_b (the attitude error between two DCMs).
double RotationAngleBetween(const Mat3& dcm_a, const Mat3& dcm_b);

/// The CPU kernels LibTorch and OpenBLAS run in this process (docs/perception.md § Reproducibility).
/// portable = true pins them to AVX2 (oneDNN's maximum ISA, ATen's CPU capability, OpenBLAS's
/// Haswell core), so that every x86-64 CPU with AVX2 and FMA computes the same floats; false leaves
/// each library to pick what the CPU offers.  The libraries read the choice once, at their first
/// use, so it is made once per process: by the first call, or else portable by the first training,
/// loading or prediction.  Throws RunError if a later call asks for the other choice.  OpenBLAS's
/// core is process-wide: the SDP solvers run on it too.
void SelectKernels(bool portable);

/// The choice in effect, for logs and records: "portable (AVX2)", "portable unavailable (no AVX2)",
/// "native" or "not chosen yet".
std::string KernelsInEffect();

class PoseNet {
 public:
  /// Trains a network on images (all of one size) and their labels; see docs/perception.md.
  /// Throws std::invalid_argument for invalid options, InputError for unusable data (sizes,
  /// count mismatch, fewer than 2 validation images, a label behind the camera or not a rotation),
  /// RunError if the loss becomes NaN/inf.  `curve` (optional) receives every epoch.
  static PoseNet Train(const std::vector<const render::Image*>& images, const std::vector<RelativePose>& labels,
                       const PoseNetOptions& net_options, const TrainOptions& train_options,
                       std::vector<EpochStats>* curve = nullptr);

  /// Batched inference (chunks of 64 images).  Throws InputError if an image has the wrong size.
  [[nodiscard]] std::vector<RelativePose> Predict(const std::vector<const render::Image*>& images) const;
  [[nodiscard]] RelativePose Predict(const render::Image& image) const;

  /// Writes the model file atomically (temporary name, then rename).  Throws RunError on I/O failure.
  void Save(const std::filesystem::path& path) const;
  /// Reads a model file; throws InputError naming the problem for a missing file, a wrong magic
  /// or format version, an input size other than expected_width_px × expected_height_px, or a
  /// truncated or corrupt file.
  static PoseNet Load(const std::filesystem::path& path, int expected_width_px, int expected_height_px);

  /// Workers of Predict (default 1), each taking whole chunks of 64 images on one LibTorch
  /// thread: the predictions do not depend on it.
  void set_inference_threads(int threads);

  const PoseNetOptions& options() const;
  int image_width_px() const;
  int image_height_px() const;

  PoseNet(PoseNet&&) noexcept;
  PoseNet& operator=(PoseNet&&) noexcept;
  ~PoseNet();

  static constexpr std::uint32_t kFormatVersion = 1;  ///< model-file format version (docs/perception.md)

 private:
  struct Impl;
  explicit PoseNet(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// References
// [1] Y. Zhou, C. Barnes, J. Lu, J. Yang, H. Li, "On the Continuity of Rotation Representations
//     in Neural Networks", CVPR 2019, §4.2 (Eq. 15–16: the 6-D representation and Gram–Schmidt).

}  // namespace rcvs::perception
