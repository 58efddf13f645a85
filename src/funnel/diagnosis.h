// The infeasibility diagnosis of the Q-problem (docs/theory.md § Infeasibility diagnosis): an
// elastic re-solve of an infeasible Q-problem names the constraint family that has to give and
// the value of that family's setting that gives it the room.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "funnel/problem.h"
#include "funnel/qproblem.h"
#include "sdp/solver.h"

namespace rcvs::funnel {

/// The constraint families of the Q-problem a user can relax (docs/theory.md § Infeasibility
/// diagnosis).  The lower bound Q ⪰ μ-region, the multipliers' signs and the objective are not
/// relaxed: μ is searched over separately, and the others have no setting.
enum class QConstraintFamily {
  kDecrease,       ///< V̇ ≤ −λ_V V on the funnel's boundary (the DMI's three vertex LMIs)
  kStateBound,     ///< Q ⪯ Q_max (rate and field-of-view constraints)
  kControl,        ///< the torque of the feedback over E_Q fits R_max
  kGainBound,      ///< ‖K̃‖ ≤ k̄ (LMI gain)
  kErrorGain,      ///< τ̃_e ≥ k̄² λ̃ (LMI gain)
  kErrorOffset,    ///< R α̃ ≤ μ λ̃: the μ-region absorbs the error offset
  kMultiplierMax,  ///< multipliers ≤ synthesis.multiplier_max
  kExit,           ///< the exit constraint of synthesis.terminal_pointing_deg
};
inline constexpr int kNumQConstraintFamilies = 8;
const char* to_string(QConstraintFamily family);

/// One family's share of an elastic re-solve: how much it had to be relaxed, where, and which
/// setting would give it that room.
struct FamilyRelaxation {
  QConstraintFamily family = QConstraintFamily::kDecrease;
  double slack = 0.0;            ///< [-] s_f, relative to the constraints' own scale
  std::string worst_constraint;  ///< the constraint of the family that needs the slack most
  std::string advice;            ///< the setting to change, and roughly to what value
  std::string setting;           ///< the scenario field the advice names first
  /// The value of `setting` at which this family alone would have the room the elastic
  /// solution gave it (NaN when no single value does).  Exact for the control bound, the exit
  /// constraint, the multiplier bound and the decay rate (the elastic optimum then satisfies the
  /// constraint unrelaxed); a first-order estimate for the others.
  double suggested = std::nan("");
  /// Relaxing this family alone restores feasibility (then `slack` and `suggested` are from
  /// that one-family re-solve); false: only together with the other families listed.
  bool alone = false;
};

/// The elastic re-solve of an infeasible Q-problem (docs/theory.md § Infeasibility diagnosis):
/// every relaxable constraint of family f gets + s_f ρ N (ρ its own scale, N the identity on
/// the block the family's setting moves) and Σ_f s_f is minimised.  Each family that needs
/// slack there is then relaxed alone; those that restore feasibility by themselves come first,
/// least slack first, and the first is the binding one.  When none does, the joint relaxation's
/// families are listed, largest slack first.
struct QProblemDiagnosis {
  bool solved = false;                  ///< the elastic problem was solved
  std::string status;                   ///< its solver status
  double mu = 0.0;                      ///< the μ (formulation "paper") or α ("iss") it was diagnosed at
  double total_slack = 0.0;             ///< Σ_f s_f of the joint relaxation at that μ
  std::vector<FamilyRelaxation> needed;  ///< the binding family first (see above)
  /// One line: "binding constraint: <family> (relaxed alone, slack s, worst: <where>): <advice>".
  std::string Summary() const;
};

/// `mu_candidates` (optional): the joint relaxation is solved at each, and the μ with the least
/// Σ_f s_f (the one closest to feasible) is diagnosed; empty: `input.mu`.
QProblemDiagnosis DiagnoseQProblem(const FunnelProblem& problem, const QProblemInput& input,
                                   const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                                   const std::vector<double>& mu_candidates = {});

}  // namespace rcvs::funnel
