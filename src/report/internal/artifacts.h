// The run directory's artifacts as the report reads them.  LoadReportInputs reads every one the
// report needs, up front; a failure is an InputError naming the file and the field.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/json_io.h"
#include "core/types.h"
#include "errormodel/error_profile.h"
#include "funnel/certificate.h"
#include "guidance/nominal.h"
#include "verify/verify_record.h"

namespace rcvs::report::internal {

using nlohmann::json;

/// Typed field access (core/json_io.h) under the report's short names.
inline double Num(const json& j, const std::string& key, const std::string& where) { return JsonNumber(j, key, where); }
inline bool Bool(const json& j, const std::string& key, const std::string& where) { return JsonBool(j, key, where); }
inline const json& Field(const json& j, const std::string& key, const std::string& where) { return JsonMember(j, key, where); }

/// A funnel.json / funnel_uniform.json as the report draws it: the record of funnel/certificate.h
/// and the first-order hold between its nodes.
struct Funnel : funnel::FunnelRecord {
  Funnel() = default;
  explicit Funnel(funnel::FunnelRecord record) : funnel::FunnelRecord(std::move(record)) {}

  /// First-order hold between the nodes (clamped to the horizon).
  Mat6 QAt(double tt) const;
  Mat3 RAt(double tt) const;
  /// The gain the certified law applies at t (funnel::HeldGain of the file's gain schedule:
  /// the held K of a fixed gain, Y(t) Q(t)⁻¹ of an LMI gain), physical.
  MatX KAt(double tt) const;
  /// The certified feedback range K(t) Q(t) K(t)ᵀ.
  Mat3 FeedbackRangeAt(double tt) const;

 private:
  int Interval(double tt, double* w) const;
};

/// allow_infeasible: the uniform baseline's file may record a failed synthesis (converged = false,
/// no nodes, uniform_s / uniform_l); the result then has no nodes.
Funnel LoadFunnel(const std::filesystem::path& p, bool allow_infeasible = false);

/// One kept Monte Carlo run (mc_trajectories.csv).
struct McRun {
  int run = 0;
  std::vector<double> t;
  std::vector<Vec6> eta;
  std::vector<Vec3> u;
};
using Trajectories = std::map<std::string, std::vector<McRun>>;  ///< campaign → runs, in file order

/// Throws InputError "<file>:<line>: ..." on a malformed row.
Trajectories LoadTrajectories(const std::filesystem::path& p);

/// One row of error_samples.csv (rcvs errmodel): a sample of the composed map.
struct ErrorSample {
  bool fit = false;      ///< split S1 (the fit); otherwise held out (S2)
  double t = 0;          ///< [s]
  double eta_norm = 0;   ///< [-] |Dη| (scaled)
  double e_norm = 0;     ///< [-] |De| (scaled)
  double bound = 0;      ///< [-] s|Dη| + l at the sample
};

/// Every artifact the report reads.  Required: nominal.csv, funnel.json, funnel_uniform.json,
/// verify.json, gains.json.  Optional (a note when absent): mc_trajectories.csv, error_model.json;
/// error_samples.csv is read only with a learned error model.
struct ReportInputs {
  guidance::NominalTrajectory nominal;
  Funnel funnel;
  Funnel uniform;                     ///< no nodes when the uniform baseline is infeasible
  verify::VerifyRecord verify;                ///< verify.json
  funnel::GainsRecord gains;                  ///< gains.json
  Trajectories trajectories;          ///< empty when mc_trajectories.csv is absent
  std::optional<errormodel::ErrorProfile> learned;  ///< error_model.json
  std::string method;                 ///< error_model.json method ("" without the file)
  std::vector<ErrorSample> error_samples;
  std::vector<std::string> notes;     ///< absent optional artifacts and similar, for the page
};

ReportInputs LoadReportInputs(const std::filesystem::path& run_dir);

/// The entry volume ratio of the state-dependent funnel to the uniform baseline, as the page
/// prints it (or why there is none).
std::string EntryVolumeRatioText(const Funnel& funnel, const Funnel& uniform);

}  // namespace rcvs::report::internal
