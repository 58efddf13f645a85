// funnel.json (format "rcvs.funnel/1", docs/funnel.md): a self-contained certificate that a program
// without this code can re-check.  Physical units for Q, Y, K, Q_max, R_max, A, B, the nominal;
// the structured-nonlinearity data, γ, γ_e, s, l, μ and the multipliers refer to the scaled
// coordinates η̃ = D η, ξ̃ = D_u ξ given by `scaling` and `control_scaling` (docs/funnel.md).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "funnel/gamma_iteration.h"

namespace rcvs {

/// The certificate as JSON (also carries the fine nominal table so that x̄(t), ū(t) between
/// nodes are exact, and the iteration history).
nlohmann::json FunnelToJson(const FunnelProblem& problem, const FunnelSynthesis& synthesis,
                            const NominalTrajectory& nominal);

/// The nonlinearity channel a funnel.json was synthesised with (InputError naming the key when
/// it is missing or unknown): the FunnelProblem that reads it back must use the same E, F.
NonlinearityChannel FunnelChannelFromJson(const nlohmann::json& j, const std::string& source);

/// The gain schedule of a funnel.json ("lmi" when the key is absent: files written before fixed
/// gains existed); InputError naming the key when it is unknown.
GainSource FunnelGainFromJson(const nlohmann::json& j, const std::string& source);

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

/// The controller export (docs/export.md): gains.csv — one row per node with t, Q (36, row-major),
/// Y (18), for a fixed gain K (18), A (36) and the constant B (18), physical — read by
/// include/rcvs/gain_schedule.h together with nominal.csv; gains.json carries the same plus x̄, ū,
/// K at the nodes and the scaling.
void WriteGainsCsv(std::ostream& os, const FunnelProblem& problem, const QProblemSolution& solution);
nlohmann::json GainsToJson(const FunnelProblem& problem, const QProblemSolution& solution);

/// Typed field access for funnel.json readers: InputError "<where>.<key>: missing" (or "not a
/// number", or the matrix's shape) instead of a JSON library exception.
double JsonNumber(const nlohmann::json& o, const std::string& key, const std::string& where);
MatX JsonMatrix(const nlohmann::json& o, const std::string& key, int rows, int cols, const std::string& where);

/// Physical ↔ scaled conversions.
Mat6 QToPhysical(const FunnelProblem& p, const Mat6& Q_scaled);
MatX YToPhysical(const FunnelProblem& p, const MatX& Y_scaled);
Mat3 RToPhysical(const FunnelProblem& p, const Mat3& R_scaled);

}  // namespace rcvs
