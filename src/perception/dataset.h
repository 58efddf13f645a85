// The image sets of paper Sect. II.B (and its Fig. 6): S0 for training, S1 for the slope
// bounds of the error model, S2 held out.  A dataset is planned deterministically from the
// scenario (no rendering), then rendered into <root>/<split>/NNNNNN.png with labels.csv beside
// the images.  docs/dataset.md describes the sampling and every labels.csv column.
//
// Perturbations are drawn in the scaled coordinates of the synthesis, η̃ = D (x − x̄(t)),
// D = diag(1/σ_s I, 1/ω_s I) (scenario [scaling]), so "inside B_r" means ‖η̃‖ ≤ r:
//   S0: per stamp one image on the nominal, the rest uniform in the 6-D ball ‖η̃‖ ≤ factor · r;
//   S1: per stamp one image on the nominal (the anchor x_d of γ and s), then attitude-only
//       deviations, uniform direction, ‖δσ̃‖ uniform on [0, r], δω̃ = 0 (the image depends on σ
//       only, so a bound in ‖δσ̃‖ is a bound in ‖η̃‖ ≥ ‖δσ̃‖);
//   S2: uniform direction in 6-D, ‖η̃‖ uniform on [0, r], from an independent random stream.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/io.h"
#include "core/scenario.h"
#include "core/types.h"
#include "guidance/nominal.h"
#include "render/image.h"

namespace rcvs::perception {

enum class Split { kS0 = 0, kS1 = 1, kS2 = 2 };
std::string_view SplitName(Split split);  ///< "S0", "S1", "S2"

struct DatasetSample {
  int index = 0;                 ///< [-] position in the split (image file NNNNNN.png)
  int stamp = 0;                 ///< [-] index of the time stamp in the split's grid
  double stamp_t = 0.0;          ///< [s] the stamp's time (the split's grid)
  double t = 0.0;                ///< [s] the sample's time: the stamp's in S0 and S1, uniform in its cell in S2 (core/stamp_cells.h)
  bool on_nominal = false;       ///< η̃ = 0
  Vec6 eta_scaled = Vec6::Zero();  ///< [-] η̃ = D (x − x̄(t))
  Vec3 sigma_BN = Vec3::Zero();  ///< [-] true ego attitude
  Vec3 omega_BN_B = Vec3::Zero();  ///< [rad/s] true ego rate
  Vec3 r_BT_H = Vec3::Zero();    ///< [m] ego relative to the target, Hill frame
  Vec3 r_TB_C = Vec3::Zero();    ///< [m] target relative to the camera, camera frame C = B
  Vec3 sigma_CT = Vec3::Zero();  ///< [-] MRP of the camera frame relative to the target body frame
  double u_px = 0.0;             ///< [px] image column of the target's centre (camera (P1)–(P2), with distortion)
  double v_px = 0.0;             ///< [px] image row of the target's centre
  bool in_view = false;          ///< the target's centre projects inside the image
  std::uint64_t noise_seed = 1;  ///< [-] sensor-noise seed of the image (< 2^53, exact in CSV)
};

struct Dataset {
  Split split = Split::kS0;
  std::vector<double> stamp_times;  ///< [s] the split's time grid
  std::vector<DatasetSample> samples;
};

/// Plans one split from the scenario's [dataset], [scaling] and seeds and the nominal trajectory
/// (no rendering; identical on every run).  Throws InputError if the nominal does not cover [0, T].
Dataset PlanDataset(const Scenario& scenario, const guidance::NominalTrajectory& nominal, Split split);

/// The image file of a sample, relative to the dataset root: "S0/000042.png".
std::filesystem::path SampleImagePath(Split split, int index);

/// labels.csv of a split and back (validated: InputError naming the file and column).
CsvTable DatasetToCsv(const Dataset& dataset);
Dataset DatasetFromCsv(const CsvTable& table, Split split, const std::string& source);

struct DatasetRenderStats {
  int rendered = 0;      ///< images rendered by this call
  int reused = 0;        ///< images already present from an earlier (interrupted) run of the same plan
  double seconds = 0.0;  ///< wall time
};

/// Renders every image of the given splits that is missing under root (images written
/// atomically; a plan whose hash differs from the one recorded in <split>/plan.hash starts the
/// split afresh), in parallel over images with `threads` workers, with a progress bar; writes
/// each labels.csv last (atomically).  Deterministic: same scenario → byte-identical images,
/// independent of the thread count.
DatasetRenderStats RenderDatasets(const Scenario& scenario, const std::vector<Dataset>& datasets,
                                  const std::filesystem::path& root, int threads, bool quiet);

/// Reads labels.csv of a split under root.
Dataset LoadDataset(const std::filesystem::path& root, Split split);

/// Decodes the split's images (parallel); InputError naming a missing or wrong-size image.
std::vector<render::Image> LoadDatasetImages(const std::filesystem::path& root, const Dataset& dataset,
                                             const CameraConfig& camera, int threads);

}  // namespace rcvs::perception
