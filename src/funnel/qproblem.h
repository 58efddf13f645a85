// The Q-problem (paper Problem 2, Eq. 54) with the corrections docs/theory.md items 1–3, 6–8,
// in scaled coordinates.  Decision variables: Q_k (6×6), Y_k (3×6) at every node, first-order hold
// between nodes; τ̃, τ̃_e, α̃, λ̃ constant on each interval.  With A(σ), Q(σ), Y(σ) the FOH on an
// interval and
//   M(A, Q, Y) = [ QAᵀ + AQ + BY + YᵀBᵀ − Q̇ + λ_V Q    T₃ ]
//                [ T₃ᵀ                                   T₄ ],
//   T₃ = [τ̃E, τ̃_e B, γ QFᵀ, Q C_μᵀ, √s_q Q],  T₄ = diag(−τ̃I, −τ̃_e I, −τ̃I, −α̃I, −λ̃I),
// the DMI M(A(σ), Q(σ), Y(σ)) ⪯ 0 on [0, 1] is implied by the 3 LMIs of the temporal
// decomposition (n_M = 2): M(A_k, Q_k, Y_k) ⪯ 0, M(A_{k+1}, Q_{k+1}, Y_{k+1}) ⪯ 0 and
// ½[M(A_k, Q_{k+1}, Y_{k+1}) + M(A_{k+1}, Q_k, Y_k)] ⪯ 0, because M(σ) is their combination
// with the non-negative weights (1−σ)², 2σ(1−σ), σ².  Further:
//   τ̃_e ≥ k̄² λ̃ (γ_e = k̄),  R α̃ ≤ μ λ̃ (R = (1 + 1/ε) l²),  s_q = (1 + ε) s²      (items 1, 8)
//   Q_k ⪯ bound_k,  Q_k ⪰ max(q_lo,k, μ) I                                            (items 2, 3)
//   [(1+β)⁻² Q_k, Y_kᵀ; Y_k, R_max,k] ⪰ 0,  β = (s √λmax(bound) + l)/√q_lo             (item 2)
//   [k̄² I, Y_k; Y_kᵀ, 2ν Q_k − ν² I] ⪰ 0  ⟹  ‖Y_k Q_k⁻¹‖ ≤ k̄                         (item 8)
//   maximise (det Q_0)^{1/6} (same maximiser as log det Q(t0))                          (item 7)
// That is formulation "paper".  Formulation "iss" (docs/theory.md § Bounded-disturbance form)
// drops the μ-region: the offsets l (per channel) and the interpolation defect d̄ are bounded
// disturbances paid on ∂E_Q from the offset budget α, so the corner is
// QAᵀ + AQ + BY + YᵀBᵀ − Q̇ + (λ_V + α)Q, the QC_μᵀ column is replaced by an offset column
// (k̄ l B̃ with −β I; l_c B̃K̃P_cᵀ with −β_c I for a fixed gain), a defect column d̄ I with −β_d I
// is added, the slope column is s Q (no Young split), Σβ + β_d ≤ α, and Q ⪰ q_lo I (LMI gain)
// or Q ⪰ 0 (fixed gain) without μ.
#pragma once

#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "funnel/problem.h"
#include "funnel/sampled_data.h"
#include "sdp/solver.h"

namespace rcvs::funnel {

struct QProblemInput {
  std::vector<Mat6> bound;     ///< Q_k ⪯ bound_k (scaled), per node
  std::vector<Mat3> R_max;     ///< scaled, per node
  std::vector<double> gamma;   ///< per interval (0: no nonlinearity channel)
  double mu = -1.0;            ///< μ of the μ-region (formulation "paper"); < 0: synthesis.mu
  double offset_budget = -1.0; ///< α [1/s] (formulation "iss"); < 0: synthesis.offset_budget_per_s
  /// Per interval, d̄_j = sup‖d̃‖ of the interpolation defect (docs/theory.md § Rigorous γ), the
  /// defect offset of formulation "iss" (empty: 0, the γ = 0 start before any bound exists).
  std::vector<double> defect;
  /// Instead of maximising the entry volume: minimise w_z·z + w_r·r with z ≥ λmax(W Q̃(tf) Wᵀ)
  /// (the exit's first-order term, W of MakeExitConstraint) and r ≥ λmax of Q̃(tf)'s σ block
  /// (the roll extent's curvature terms), subject to (det Q̃(t0))^(1/6) ≥ entry_floor
  /// (synthesis.entry_fraction; docs/theory.md § Bounded-disturbance form).  entry_floor ≤ 0: off.
  double entry_floor = 0.0;
  /// The objective in units of the current funnel's values z₀, r₀ (so the SDP's variables are
  /// O(1)): weight_z·z/z₀ + weight_r·r/r₀.
  double exit_weight_z = 1.0, exit_weight_r = 0.0;
  double exit_scale_z = 1.0, exit_scale_r = 1.0;
  double decay_rate = -1.0;    ///< λ_V [1/s]; < 0: synthesis.decay_rate_per_s
  /// The perception bound (every s, l and channel s_c, l_c) scaled by this factor before the
  /// hold and the constants (the robustness margin of docs/theory.md § Robustness margin).
  double error_scale = 1.0;  ///< 1 unless set: SolveQProblem's callers pass synthesis.error_margin
  /// The decrease condition's 6×6 corner kept this far below zero (absolute; SolveQProblem
  /// sets it when it re-solves after a failed vertex check).
  double decrease_margin = 0.0;
  /// SolveQProblem re-solves a solution that fails the vertex proof (false: one solve).
  bool polish = true;
};


struct IntervalMultipliers {
  double tau = 0.0;     ///< τ̃
  double tau_e = 0.0;   ///< τ̃_e
  double alpha = 0.0;   ///< α̃
  double lambda = 0.0;  ///< λ̃
  /// [uncertainty]'s input channel (docs/theory.md § The real world in the proof), each part
  /// with a multiplier of its own: τ̃_u of the feedback's part w₁ (‖w₁‖ ≤ ε‖B̃_ωK̃η̃‖) and τ̃_w of
  /// the error part's slope w₂ (‖w₂‖ ≤ σ_j‖η̃‖). 0 where the part is absent.
  double tau_input = 0.0;
  double tau_input_error = 0.0;
  /// Fixed-gain funnels (docs/theory.md § Fixed-gain funnel): per error channel c, λ̃_c (the
  /// error's inverse multiplier) and α̃_c (the μ-region's inverse multiplier of the channel's
  /// share of the offset).
  std::array<double, 3> lambda_c{};
  std::array<double, 3> alpha_c{};
  /// Formulation "iss" (docs/theory.md § Bounded-disturbance form): the offset multipliers β
  /// (LMI gain) or β_c per channel (fixed gain), and β_d of the defect, with Σβ + β_d ≤ α.
  double offset = 0.0;
  std::array<double, 3> offset_c{};
  double defect = 0.0;
  /// Σβ + β_d: what the offsets and the defect take of the budget α (the budget row is α − this ≥ 0).
  double OffsetBudgetSpent(bool fixed_gain) const {
    return (fixed_gain ? offset_c[0] + offset_c[1] + offset_c[2] : offset) + defect;
  }
};

/// The Minkowski split of formulation "iss" (docs/theory.md § Bounded-disturbance form): an error
/// with ‖e‖ ≤ a + l (a = s‖η̃‖) is e = slope + offset with slope = e·min(1, a/‖e‖), ‖slope‖ ≤ a,
/// and ‖offset‖ = max(0, ‖e‖ − a) ≤ l; conversely every such sum has ‖e‖ ≤ a + l.
struct ErrorSplit {
  VecX slope, offset;
};
ErrorSplit SplitError(const VecX& e, double slope_bound);

/// Constants derived from the input and the scenario (recorded in funnel.json).
struct QProblemConstants {
  std::vector<double> q_lo;   ///< per node
  std::vector<double> nu;     ///< per node
  std::vector<double> beta;   ///< per node (max over the adjacent intervals)
  std::vector<double> beta_interval;
  std::vector<double> eps;    ///< per interval, ε of item 1
  std::vector<double> s_q;    ///< per interval, (1+ε)s²
  std::vector<double> R;      ///< per interval, (1+1/ε)l²
  /// Fixed gain, per interval and channel: ε_c, s_q,c = (1+ε_c)s_c², R_c = (1+1/ε_c)l_c².
  std::vector<std::array<double, 3>> eps_c, s_qc, R_c;
  /// Fixed gain, per interval and torque axis i: the room left for k̃_iᵀη̃ once the error's share
  /// is paid, (1 − c_i)² with c_i = Σ_c max_nodes ‖P_c k̃_i‖ (s_c√λmax(bound) + l_c) / √min_nodes R̃_ii
  /// (k̃_iᵀ row i of K̃; docs/theory.md § Fixed-gain funnel, "Control condition"); the control
  /// LMIs are k̃_i(t)ᵀQ(t)k̃_i(t) ≤ (1 − c_i)² R̃_ii(t), one per axis.
  std::vector<Vec3> ctrl_shrink;
  /// Per interval, the error bound of the sampled-data law (docs/theory.md § Sampled-data
  /// feedback): every constant above uses its s, l, s_c, l_c, which equal the interval's
  /// perception bound when synthesis.control_period_s = 0.
  std::vector<SampledDataBound> held;
  std::string hold_failure;  ///< non-empty: the hold bound does not close (h too long); says where
  /// The μ-region {‖C_μ η̃‖² < μ} (scaled); C_μ = I (docs/theory.md § Fixed-gain funnel records
  /// why a channel-shaped region was not kept).
  Mat6 C_mu = Mat6::Identity();
  double lambda_V = 0.0, mu = 0.0, k_bar = 0.0;
  double eps_setting = 0.0;  ///< synthesis.eps (0: per-interval choice)
  Formulation formulation = Formulation::kPaper;
  bool iss() const { return formulation == Formulation::kIss; }
  /// Formulation "iss": α [1/s] and, per interval, d̄_j (the defect offset).  s_q, s_q,c are then
  /// s², s_c² and R, R_c are l², l_c² (the Minkowski split needs no Young inequality), eps 0; μ 0.
  double offset_budget = 0.0;
  std::vector<double> defect;
  /// The real world's input channel (docs/theory.md § The real world in the proof): the feedback
  /// torque is applied as (I + E_ω)B̃ξ̃, ‖E_ω‖ ≤ ε = input_gain (InputGainFraction), so the rate
  /// rows carry w₁ with ‖w₁‖ ≤ ε‖B̃K̃η̃‖ and w₂ with ‖w₂‖ ≤ input_error_slope_j ‖η̃‖ (+ the
  /// offset ε Σ_c k_c l'_c, in `defect` for "iss", over √μ in the slope for "paper"), each a
  /// column with the remainder's multiplier τ.  0: no columns.
  double input_gain = 0.0;
  std::vector<double> input_error_slope;
  double error_scale = 1.0;  ///< the factor every perception bound was multiplied by (synthesis.error_margin)
};

struct QProblemSolution {
  sdp::SolveResult result;
  QProblemConstants constants;
  std::vector<Mat6> Q;
  std::vector<MatX> Y;  ///< 3×6
  std::vector<MatX> K;  ///< Y Q⁻¹ at the nodes (informative; K(t) = Y(t)Q(t)⁻¹)
  std::vector<IntervalMultipliers> multipliers;
  std::vector<double> gamma;
  double log_det_Q0 = 0.0;
  double vertex_violation = -INFINITY;  ///< max over intervals of λmax/max(1, ‖M‖) of the vertex matrices
  double vertex_proof_margin = -INFINITY;  ///< ProveDecreaseVertices' margin (> 0: proved for every t)
  double decrease_margin = 0.0;         ///< the margin of the solve that was kept (0: none needed)
  int resolves = 0;                     ///< re-solves after a failed vertex check (SolveQProblem)
  std::string message;  ///< on failure: which constraint family to relax
  bool ok() const { return result.HasSolution(); }
};

/// The exit constraint of synthesis.terminal_pointing_deg on the last node (docs/theory.md
/// § Certified terminal pointing bound): W Q̃_tf Wᵀ ⪯ c² I₂ with W (2×6) = σ_s [rows y, z of
/// B(σ̄(tf))ᵀ, 0], and c the budget left for the first-order term once the nominal's own error
/// and the bound's higher-order terms (evaluated on `bound_tf`) are paid.  c ≤ 0: no funnel can
/// meet the angle (the caller reports it).
struct ExitConstraint {
  MatX W;          ///< 2×6, scaled coordinates
  double c = 0.0;  ///< [rad]
};
ExitConstraint MakeExitConstraint(const FunnelProblem& problem, const Mat6& bound_tf, double terminal_pointing_deg);

QProblemConstants ComputeQProblemConstants(const FunnelProblem& problem, const QProblemInput& input);

/// μ (C_μᵀC_μ)⁻¹: the μ-region is E of this matrix, and the funnel must contain it.
Mat6 MuRegionShape(const QProblemConstants& c);

/// One interval's multiplier variables of the LMI gain's Q-problem:
/// [τ̃, τ̃_e, α̃ (β in "iss"), λ̃, β_d, τ̃_u, τ̃_w]; a variable whose index is < 0 is not in the
/// problem (β_d of the paper form; τ̃_u and τ̃_w without the input channel).
using LmiGainMultiplierVariables = std::array<sdp::Variable, 7>;
/// The fixed gain's: [τ̃, λ̃_c ×3, α̃_c ×3 (β_c in "iss"), β_d, τ̃_u, τ̃_w].
using FixedGainMultiplierVariables = std::array<sdp::Variable, 10>;
/// Whether multiplier `index` of that layout is a variable of interval j's problem: β_d in "iss"
/// only, τ̃_u with the input channel (ε > 0), τ̃_w with the error part's slope σ_j > 0 too.
bool LmiGainMultiplierUsed(const QProblemConstants& c, int interval, int index);
bool FixedGainMultiplierUsed(const QProblemConstants& c, int interval, int index);

/// Builds the Q-problem (also used for --export-sdpa).
void BuildQProblem(const FunnelProblem& problem, const QProblemInput& input, const QProblemConstants& c,
                   sdp::Program* prog, std::vector<sdp::SymmetricVariable>* Q, std::vector<sdp::MatrixVariable>* Y,
                   std::vector<LmiGainMultiplierVariables>* mult);

/// Builds and solves the Q-problem; a solution that fails the vertex proof is re-solved
/// (QProblemInput::polish).  An infeasible one is diagnosed by DiagnoseQProblem (funnel/diagnosis.h).
QProblemSolution SolveQProblem(const FunnelProblem& problem, const QProblemInput& input,
                               const sdp::SolverBackend& backend, const sdp::SolverOptions& options);

/// max over the intervals of λmax/max(1, ‖M‖) of the three decrease vertex matrices, as computed
/// (informative: the proof is ProveDecreaseVertices); `absolute`: the largest λmax itself.
double WorstVertexViolation(const FunnelProblem& problem, const QProblemSolution& sol, double* absolute = nullptr);

/// The decrease-condition matrix M(t) evaluated numerically (independently of the Program
/// builder) with FOH Q, Y, A on the interval containing t and the interval's multipliers; the
/// certificate requires λmax(M(t)) ≤ 0.
MatX DecreaseConditionMatrix(const FunnelProblem& problem, const QProblemSolution& sol, double t);

/// How a numeric decrease matrix is evaluated: its value, or the same expression of the inputs'
/// absolute values with every sign a plus (the rounding bound's |M|_abs, docs/theory.md
/// § Rounding-safe definiteness).
enum class Evaluation { kValue, kAbsolute };

/// The longest chain of binary64 operations any entry of a numeric decrease matrix passes
/// through (a 6-term product on the 3-term B̃K̃, the corner's four-term sum, Q̇'s difference
/// and quotient, the cross vertex's mean: 16), with room: the k of the rounding bound γ_k.
inline constexpr int kVertexRoundingDepth = 40;
/// The absolute allowance per entry for underflow in the evaluation (2⁻¹⁰⁷⁴ per operation).
inline constexpr double kRoundingUnderflowAllowance = 0x1p-1000;

/// 2γ_depth·|M|_abs + the underflow allowance, entrywise and rounded up: a bound on
/// |fl(M) − M| for an M evaluated in at most `depth` roundings per term.
MatX RoundingBound(const MatX& absolute_value, int depth);

/// The proof for every t (docs/theory.md § Temporal decomposition, § Rounding-safe
/// definiteness): every vertex matrix of every interval is proved negative definite with its
/// evaluation's rounding bounded.
struct VertexProof {
  bool proved = true;
  double margin = INFINITY;   ///< min over the vertex matrices of DefinitenessProof::margin (scaled; > 0 proved)
  int interval = -1;          ///< where the margin is smallest
  double abs_violation = -INFINITY;  ///< max λmax of the vertex matrices as computed
  /// Not proved: a decrease margin on the 6×6 corner that should make the re-solve provable.
  double corner_margin_needed = 0.0;
};
VertexProof ProveDecreaseVertices(const FunnelProblem& problem, const QProblemSolution& sol);

/// The three vertex matrices of interval j's temporal decomposition, evaluated numerically:
/// M(A_j, Q_j, ·), M(A_{j+1}, Q_{j+1}, ·) and ½[M(A_j, Q_{j+1}, ·) + M(A_{j+1}, Q_j, ·)] (the
/// builder's three LMIs, with Y or the fixed gain K at the matching node).  M(σ) on the interval
/// is their combination with weights (1−σ)², 2σ(1−σ), σ² ≥ 0, so all three ⪯ 0 proves the
/// decrease condition at every t of the interval.
std::array<MatX, 3> DecreaseVertexMatrices(const FunnelProblem& problem, const QProblemSolution& sol, int interval,
                                           Evaluation evaluation = Evaluation::kValue);

/// M(A, Q, Y) of the header as an affine matrix in (Q, Y, the multipliers m = [τ̃, τ̃_e, α̃, λ̃]):
/// the builder's decrease LMIs are −M ⪰ 0 (and the robustness margin re-chooses m with it).
/// Formulation "iss" (`c.iss()`): m = [τ̃, τ̃_e, β, λ̃, β_d], the interval's l = √R and d̄ from `c`;
/// with the input channel τ̃_u, τ̃_w follow (LmiGainMultiplierVariables).
sdp::AffineMatrix DmiMatrix(const FunnelProblem& problem, const Mat6& A, const sdp::AffineMatrix& Q,
                            const sdp::AffineMatrix& Y, const sdp::AffineMatrix& Qdot,
                            const LmiGainMultiplierVariables& m, double gamma, const QProblemConstants& c, int interval);

/// The fixed-gain decrease matrix (FixedGainDmiNumeric below) as an affine matrix in (Q, the
/// multipliers m = [τ̃, λ̃_roll, λ̃_los, λ̃_rate, α̃_roll, α̃_los, α̃_rate]): `K` is data, so
/// A_cl = A + BK and the error column B K P_cᵀ are constant.
/// Formulation "iss": m = [τ̃, λ̃_c ×3, β_c ×3, β_d] (the QC_μᵀ columns become the offset
/// columns √R_c B̃K̃P_cᵀ, and the corner gains αQ); with the input channel τ̃_u, τ̃_w follow
/// (FixedGainMultiplierVariables).
sdp::AffineMatrix FixedGainDmi(const FunnelProblem& problem, const Mat6& A, const MatX& K, const sdp::AffineMatrix& Q,
                               const sdp::AffineMatrix& Qdot, const Mat6& basis, const FixedGainMultiplierVariables& m,
                               double gamma, const QProblemConstants& c, int interval);

/// M(A, Q, Y) of the header evaluated numerically (Q̇ given): an implementation independent of
/// the affine one, for tests and verification.
MatX DmiMatrixNumeric(const FunnelProblem& problem, const Mat6& A, const Mat6& Q, const MatX& Y, const Mat6& Qdot,
                      const IntervalMultipliers& m, double gamma, const QProblemConstants& c, int interval,
                      Evaluation evaluation = Evaluation::kValue);

/// The fixed-gain decrease matrix (docs/theory.md § Fixed-gain funnel), numerically:
///   [QA_clᵀ + A_cl Q − Q̇ + λ_V Q | τ̃E, γQFᵀ | λ̃_c B̃K̃P_cᵀ | √s_q,c Q | QC_μᵀ ]
///   [ ...                        | −τ̃I      | −λ̃_c I     | −λ̃_c I   | −α̃_c I],  A_cl = Ã + B̃K̃,
/// the last three column groups once per channel c; formulation "iss": the corner + αQ, the
/// QC_μᵀ group replaced by l_c B̃K̃P_cᵀ with −β_c I, and a last column d̄ I with −β_d I.
MatX FixedGainDmiNumeric(const FunnelProblem& problem, const Mat6& A, const MatX& K, const Mat6& Q, const Mat6& Qdot,
                         const Mat6& basis, const IntervalMultipliers& m, double gamma, const QProblemConstants& c,
                         int interval, Evaluation evaluation = Evaluation::kValue);

/// The certified feedback gain K̃(t) (scaled): Y(t)Q(t)⁻¹ (FOH Q, Y) for an LMI gain, the FOH
/// of the fixed gain at the nodes for a fixed-gain funnel.
MatX GainAt(const FunnelProblem& problem, const QProblemSolution& sol, double t);

/// Q(t), Y(t) by first-order hold.
Mat6 QAt(const FunnelProblem& problem, const std::vector<Mat6>& Q, double t);
MatX YAt(const FunnelProblem& problem, const std::vector<MatX>& Y, double t);

}  // namespace rcvs::funnel
