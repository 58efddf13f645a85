// funnel.json (format "rcvs.funnel/3", docs/funnel.md): a self-contained certificate that a program
// without this code can re-check.  Physical units for Q, Y, K, Q_max, R_max, A, B, the nominal;
// the structured-nonlinearity data, γ, γ_e, s, l, μ and the multipliers refer to the scaled
// coordinates η̃ = D η, ξ̃ = D_u ξ given by `scaling` and `control_scaling` (docs/funnel.md).
#pragma once

#include <array>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/json_io.h"

#include "funnel/gamma_iteration.h"

namespace rcvs::funnel {

/// The certificate as JSON (also carries the fine nominal table so that x̄(t), ū(t) between
/// nodes are exact, and the iteration history).
/// funnel.json's "bound_margins": {"scalar", "roll", "line_of_sight", "rate"} (the order of
/// SynthesisConfig::BoundMargins), and its reader (InputError naming `source` and the key when a
/// value is missing, not a number or below 1).
nlohmann::json BoundMarginsToJson(const std::array<double, 4>& margins);
std::array<double, 4> BoundMarginsFromJson(const nlohmann::json& j, const std::string& source);

/// funnel.json `uncertainty`: the [uncertainty] settings the funnel is proved with (docs/theory.md
/// § The real world in the proof); a file without it was proved with none (every field 0, false).
nlohmann::json UncertaintyToJson(const UncertaintyConfig& u);
UncertaintyConfig UncertaintyFromJson(const nlohmann::json& j, const std::string& source);

nlohmann::json FunnelToJson(const FunnelProblem& problem, const FunnelSynthesis& synthesis,
                            const guidance::NominalTrajectory& nominal);

/// The nonlinearity channel a funnel.json was synthesised with (InputError naming the key when
/// it is missing or unknown): the FunnelProblem that reads it back must use the same E, F.
NonlinearityChannel FunnelChannelFromJson(const nlohmann::json& j, const std::string& source);

/// The gain schedule of a funnel.json ("lmi" when the key is absent: files written before fixed
/// gains existed); InputError naming the key when it is unknown.
GainSource FunnelGainFromJson(const nlohmann::json& j, const std::string& source);

/// Type-checks every field of a funnel.json as FunnelToJson writes it (what any consumer may read,
/// not only what verification rebuilds), before anything reads it: InputError naming the file and
/// the field ("<source>: nodes[3].t: not a number", "<source>: nominal.t: 97 entries, nominal.u_B
/// has 100").  Absent is accepted only for what older files lack (gain_schedule, mu_search, per-node
/// gamma_sampled and gamma_terms, a history record's status, note and mu) and for the fields of a
/// fixed gain in an LMI-gain file.  allow_infeasible: the record of a failed synthesis
/// (FunnelFailureToJson) is accepted.
void CheckFunnelJson(const nlohmann::json& j, const std::string& source, bool allow_infeasible = false);

/// The record of a synthesis that found no funnel (funnel_uniform.json of an infeasible uniform
/// baseline, docs/funnel.md § Summary): converged = false, the message, the error model's source,
/// its one s and l, no nodes.
nlohmann::json FunnelFailureToJson(const std::string& message, const std::string& error_model, double uniform_s,
                                   double uniform_l);

/// Reads back what verification needs (scaled Q, Y, multipliers, γ, constants) into a
/// QProblemSolution for `problem`; InputError if the file does not match the problem.
QProblemSolution FunnelSolutionFromJson(const FunnelProblem& problem, const nlohmann::json& j, const std::string& source);

/// The per-node bounds a funnel.json records, in scaled coordinates: the bound of the final
/// Q-problem (Q ⪯ Q_bound, γ is valid on it), the feasible set Q_max of Eq. 38 and R_max.
struct FunnelBounds {
  std::vector<Mat6> bound, Q_max;
  std::vector<Mat3> R_max;
};
/// InputError naming the field ("<source>: nodes[5].Q_bound: missing") on a malformed file.
FunnelBounds FunnelBoundsFromJson(const FunnelProblem& problem, const nlohmann::json& j, const std::string& source);

/// A funnel.json read back into the FunnelProblem of its run (verify, the Python `Funnel`).
struct FunnelCertificate {
  nlohmann::json file;                     ///< the file as read
  std::shared_ptr<FunnelProblem> problem;  ///< rebuilt from the scenario and the run's nominal and error profile
  QProblemSolution solution;
  FunnelBounds bounds;
};
/// CheckFunnelJson, then the FunnelProblem of `scenario`, `nominal` and `errors` with the file's
/// nonlinearity channel and gain schedule, its solution and bounds.  InputError naming the file
/// and the field when the file is missing, malformed or does not match the problem.
FunnelCertificate ReadFunnelCertificate(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                        const errormodel::ErrorProfile& errors, const std::filesystem::path& path);
/// The same from the parsed file (`source` names it in the errors).
FunnelCertificate FunnelCertificateFromJson(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                            const errormodel::ErrorProfile& errors, nlohmann::json file,
                                            const std::string& source);

/// What the consumers that do not rebuild the FunnelProblem (the report, the run summary) read
/// from a funnel.json or funnel_uniform.json: the per-node data in physical units and the
/// synthesis record.  One reader, so that every consumer names a malformed field the same way.
struct FunnelRecord {
  std::string path;                  ///< the file it was read from
  bool converged = false;
  std::string message;               ///< "" when the file records none
  std::string error_model;           ///< the profile's source ("learned", "synthetic"); "" when not recorded
  double safe_set_radius = NAN;      ///< [-] r of the scaled safe set (NaN without nodes)
  double mu = NAN;                   ///< [-] μ of the μ-region (formulation "paper"; 0 for "iss"; NaN without nodes)
  Formulation formulation = Formulation::kIss;
  double offset_budget = NAN;        ///< [1/s] α (formulation "iss"; 0 for "paper")
  double error_margin = NAN;         ///< [-] the perception bound's design factor c_design
  /// [-] each bound's own margin on top of it (scalar, roll, line of sight, rate); 1 when not recorded
  std::array<double, 4> bound_margins{1.0, 1.0, 1.0, 1.0};
  double lambda_V = NAN;             ///< [1/s]
  double k_bar = NAN;                ///< [-] gain bound in the scaled coordinates
  double uniform_s = NAN, uniform_l = NAN;  ///< a failed uniform baseline's one s and l (NaN otherwise)
  std::vector<double> t;             ///< [s] node times, increasing
  std::vector<double> s, l, gamma;   ///< [-] per node, scaled
  std::vector<Mat6> Q, Q_max;        ///< physical
  std::vector<MatX> Y;               ///< 3×6, physical
  std::vector<MatX> K;               ///< 3×6, physical: the gain at the nodes
  GainSource gain_schedule = GainSource::kLmi;  ///< how K(t) is held between the nodes (HeldGain)
  std::vector<Mat3> R_max;           ///< physical
  std::vector<IterationRecord> history;  ///< kappa_history: every Q-problem of the γ-iteration
  nlohmann::json solver = nlohmann::json::object();  ///< the backend's record, for display
  /// The design search's record (docs/funnel.md § Design search): the values it chose (scenario
  /// field, value; empty: the settings as given), its verdict and the number of syntheses (0 and
  /// "" for files written before it).
  std::vector<std::pair<std::string, double>> design_chosen;
  std::string design_verdict;
  int design_syntheses = 0;

  bool HasNodes() const { return !t.empty(); }
  /// (det Q(t0))^(1/6) of the physical entry ellipsoid E_Q(t0).
  double EntryVolume() const;
};

/// Reads a funnel.json: InputError naming the field ("<source>: nodes[5].Y: missing", "<source>:
/// format is ..., expected \"rcvs.funnel/3\""), Q(t) positive definite at every node, the node
/// times increasing.  allow_infeasible: a record of a failed synthesis (converged = false, no
/// nodes, as funnel_uniform.json records an infeasible baseline) is accepted and has no nodes.
FunnelRecord FunnelRecordFromJson(const nlohmann::json& j, const std::string& source, bool allow_infeasible = false);
/// The same from the file (InputError when it is missing or not JSON).
FunnelRecord ReadFunnelRecord(const std::filesystem::path& path, bool allow_infeasible = false);

/// What a consumer reads from gains.json (format "rcvs.gains/1", docs/export.md); the reader
/// type-checks every field GainsToJson writes (InputError "<path>: nodes[2].K: missing").
struct GainsRecord {
  std::string format;
  int num_nodes = 0;
};
GainsRecord ReadGainsRecord(const std::filesystem::path& path);

/// The controller export (docs/export.md): gains.csv — one row per node with t, Q (36, row-major),
/// Y (18), for a fixed gain K (18), A (36) and the constant B (18), physical — read by
/// include/rcvs/gain_schedule.h together with nominal.csv; gains.json carries the same plus x̄, ū,
/// K at the nodes and the scaling.
void WriteGainsCsv(std::ostream& os, const FunnelProblem& problem, const QProblemSolution& solution);
nlohmann::json GainsToJson(const FunnelProblem& problem, const QProblemSolution& solution);

/// Physical ↔ scaled conversions.
Mat6 QToPhysical(const FunnelProblem& p, const Mat6& Q_scaled);
MatX YToPhysical(const FunnelProblem& p, const MatX& Y_scaled);
Mat3 RToPhysical(const FunnelProblem& p, const Mat3& R_scaled);

}  // namespace rcvs::funnel
