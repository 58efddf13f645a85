// verify from first principles (docs/verify.md § Provenance): every constant funnel.json records
// is recomputed from the upstream artifacts (nominal.csv, the error profile) and the scenario,
// and the file must agree — a funnel synthesised with another error model, an edited number or
// a stale file fails, naming what disagrees.  Also Q_bound ⪯ Q_max with Q_max re-solved.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "funnel/certificate.h"
#include "guidance/nominal.h"
#include "sdp/solver.h"

namespace rcvs::verify {

struct ProvenanceCheck {
  bool holds = false;
  int compared = 0;                     ///< numbers compared
  double max_relative_deviation = 0.0;  ///< over the recomputed constants (tolerance 1e-9; Q_max 1e-6)
  std::vector<std::string> mismatches;  ///< "nodes[3].s_q: funnel.json 0.0123, recomputed 0.0456" (all of them)
  /// max_k λmax(Q_bound,k − Q_max,k)/λmax(Q_max,k), Q_max re-solved from the scenario (≤ 1e-6 holds).
  double bound_outside_qmax = 0.0;
  double seconds = 0.0;
};

/// `funnel` is the parsed funnel.json that `sol` and `bounds` were read from, `problem` the
/// problem rebuilt from the scenario and the upstream artifacts.
ProvenanceCheck CheckFunnelProvenance(const funnel::FunnelProblem& problem, const funnel::QProblemSolution& sol,
                                      const funnel::FunnelBounds& bounds, const nlohmann::json& funnel,
                                      const sdp::SolverBackend& backend, const sdp::SolverOptions& options);

}  // namespace rcvs::verify

namespace rcvs::verify {

/// What a consumer reads is what verify checked (docs/verify.md § The exported controller): the
/// fields of funnel.json that the header, Python and a flight computer read — the node times,
/// the nominal at the nodes and its fine table, A, B, K (the tracking gain recomputed from the
/// scenario; for the LMI gain Y Q⁻¹ of the file's own Y, Q), the control period — equal, bit for
/// bit, the values verify rebuilt and checked; for the tracking gain Y = K Q to 1e-12 of ‖K‖‖Q‖
/// (Y is derived there, never flown); and gains.csv and gains.json, when present, repeat
/// funnel.json's nodes bit for bit.  Every difference is one line of `mismatches`.
struct ExportCheck {
  bool holds = false;
  int compared = 0;                     ///< numbers compared
  std::vector<std::string> mismatches;  ///< "gains.csv row 3 K_12: 0.5 (funnel.json 1)" (at most 20, then a count)
};
ExportCheck CheckExportedController(const funnel::FunnelProblem& problem, const nlohmann::json& funnel,
                                    const guidance::NominalTrajectory& nominal, const std::filesystem::path& run_dir);

}  // namespace rcvs::verify
