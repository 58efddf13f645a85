// The infeasibility diagnosis (funnel/diagnosis.h, docs/theory.md § Infeasibility diagnosis):
// the Q-problem re-solved elastically, each family's share of the slack, and the setting that
// would give that family its room.
#include "funnel/diagnosis.h"

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/eigenvalues.h"
#include "core/io.h"
#include "core/log.h"
#include "funnel/internal/qproblem_build.h"
#include "funnel/qmax.h"

namespace rcvs::funnel {

using internal::ConstraintSink;

const char* to_string(QConstraintFamily f) {
  switch (f) {
    case QConstraintFamily::kDecrease: return "decrease condition";
    case QConstraintFamily::kStateBound: return "state bound";
    case QConstraintFamily::kControl: return "control bound";
    case QConstraintFamily::kGainBound: return "gain bound";
    case QConstraintFamily::kErrorGain: return "error gain";
    case QConstraintFamily::kErrorOffset: return "error offset";
    case QConstraintFamily::kMultiplierMax: return "multiplier bound";
    case QConstraintFamily::kExit: return "exit constraint";
  }
  return "?";
}

std::string QProblemDiagnosis::Summary() const {
  if (!solved) return "the elastic re-solve that names the binding constraint failed (" + status + ")";
  if (needed.empty()) return "the elastic re-solve needs no slack (the Q-problem is feasible to its tolerance)";
  const FamilyRelaxation& b = needed.front();
  std::string out;
  if (b.alone) {
    out = "binding constraint: " + std::string(to_string(b.family)) + " (relaxed alone, slack " + FormatShort(b.slack) +
          ", worst: " + b.worst_constraint + "): " + b.advice;
    std::string others;
    for (size_t i = 1; i < needed.size(); ++i)
      if (needed[i].alone) others += (others.empty() ? "" : ", ") + std::string(to_string(needed[i].family));
    if (!others.empty()) out += "; relaxing " + others + " alone would also do";
  } else {
    out = "no single constraint family restores feasibility; relaxed together:";
    for (size_t i = 0; i < needed.size(); ++i)
      out += (i ? ", " : " ") + std::string(to_string(needed[i].family)) + " (slack " + FormatShort(needed[i].slack) + ")";
    out += "; the largest, " + std::string(to_string(b.family)) + " (worst: " + b.worst_constraint + "): " + b.advice;
  }
  return out;
}

namespace {

// The start value a candidate sets: μ (formulation "paper") or the offset budget α ("iss").
bool Iss(const FunnelProblem& p) { return p.scenario().synthesis.formulation == Formulation::kIss; }
double StartOf(const FunnelProblem& p, const QProblemInput& in) { return Iss(p) ? in.offset_budget : in.mu; }
void SetStart(const FunnelProblem& p, QProblemInput* in, double v) { (Iss(p) ? in->offset_budget : in->mu) = v; }

// One elastic re-solve: the Q-problem with the families of `relax` relaxed, min Σ s_f.
struct ElasticSolve {
  sdp::Program prog;
  std::unique_ptr<ConstraintSink> sink;
  std::vector<sdp::SymmetricVariable> Qv;
  sdp::SolveResult result;
  VecX x0;  // the optimum with the slacks zeroed: each constraint's own value
};

std::unique_ptr<ElasticSolve> SolveElastic(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                                           unsigned relax, const sdp::SolverBackend& backend,
                                           const sdp::SolverOptions& options) {
  auto e = std::make_unique<ElasticSolve>();
  e->sink = std::make_unique<ConstraintSink>(&e->prog, relax);
  std::vector<sdp::MatrixVariable> Yv;
  std::vector<LmiGainMultiplierVariables> mv;
  std::vector<FixedGainMultiplierVariables> fixed_mv;
  internal::BuildInto(p, in, c, *e->sink, &e->Qv, &Yv, &mv, &fixed_mv);
  e->result = backend.Solve(e->prog, options);
  if (!e->result.HasSolution() && e->result.status != sdp::SolveStatus::kInfeasible) {
    // The elastic problem can be badly scaled where the original is far from feasible: the
    // other interior-point method gets a second try.
    const std::string other = backend.name() == "sdpa" ? "dsdp" : "sdpa";
    spdlog::info("synthesize: elastic re-solve {} with {}; trying {}", to_string(e->result.status), backend.name(), other);
    e->result = sdp::MakeBackend(other)->Solve(e->prog, options);
  }
  if (e->result.HasSolution()) {
    e->x0 = e->result.x;
    for (int f = 0; f < kNumQConstraintFamilies; ++f) {
      const sdp::Variable v = e->sink->slack(static_cast<QConstraintFamily>(f));
      if (v.index >= 0) e->x0(v.index) = 0.0;
    }
  }
  return e;
}


// One family's rows at an elastic optimum, and what its suggestions read.
struct FamilyRows {
  const FunnelProblem& p;
  const QProblemInput& in;
  const QProblemConstants& c;
  const ElasticSolve& e;
  double slack = 0.0;                            // s_f at the optimum
  const ConstraintSink::Row* worst = nullptr;    // the row furthest from holding without its slack
  std::vector<const ConstraintSink::Row*> rows;  // every row of the family, in program order
  Mat6 Qnode(int k) const {
    Mat6 Q = e.result.GetSolution(e.Qv[k]);
    return Mat6(0.5 * (Q + Q.transpose()));
  }
};

// The family's constraint that is furthest from holding without its slack.
const ConstraintSink::Row* WorstRow(const ElasticSolve& e, QConstraintFamily fam) {
  const ConstraintSink::Row* worst = nullptr;
  double worst_violation = -INFINITY;
  for (const auto& row : e.sink->rows()) {
    if (row.family != fam) continue;
    double value;
    if (row.lmi) {
      const MatX M = e.prog.EvaluateLmi(sdp::LmiId{row.index}, e.x0);
      value = SymmetricLambdaMin(M);
    } else {
      value = e.prog.linear_constraints()[row.index].expr.Evaluate(e.x0);
    }
    const double violation = -value / row.rho;
    if (violation > worst_violation) {
      worst_violation = violation;
      worst = &row;
    }
  }
  return worst;
}

// With λ' = λ_V − δ a decrease row is N + δ[D 0; 0 0] ⪰ 0 at the elastic optimum, N the row
// without slack and D its Q (Q_j, Q_{j+1} or their mean for the cross term).  N₂₂ is the
// diagonal of multipliers, so by the Schur complement the least δ is
// λmax(−D^{-1/2}(N₁₁ − N₁₂N₂₂⁻¹N₂₁)D^{-1/2}); the largest over the rows is returned.
double DecayRateDeficit(const FamilyRows& f) {
  double delta = 0.0;
  for (const auto* row : f.rows) {
    const MatX N = f.e.prog.EvaluateLmi(sdp::LmiId{row->index}, f.e.x0);
    const int m2 = static_cast<int>(N.rows()) - 6;
    const MatX N22 = N.bottomRightCorner(m2, m2) + 1e-12 * MatX::Identity(m2, m2);
    const Mat6 S = N.topLeftCorner(6, 6) - N.topRightCorner(6, m2) * N22.ldlt().solve(N.bottomLeftCorner(m2, 6));
    const Mat6 D = row->tag == 0   ? f.Qnode(row->where)
                   : row->tag == 1 ? f.Qnode(row->where + 1)
                                   : Mat6(0.5 * (f.Qnode(row->where) + f.Qnode(row->where + 1)));
    const Eigen::GeneralizedSelfAdjointEigenSolver<Mat6> ges(Mat6(-0.5 * (S + S.transpose())), D);
    delta = std::max(delta, ges.eigenvalues().maxCoeff());
  }
  return delta;
}

// The decrease family: δ (DecayRateDeficit) holds at the elastic optimum's Q and multipliers,
// which were not chosen for λ': the value is confirmed (or found, by bisection on [0, λ_V]) with
// re-solves of the Q-problem.  The decay rate is one setting for every μ the search tries: a
// rate that is feasible at another candidate μ restores the synthesis too, so each is tried
// (the diagnosed μ first).
void SuggestDecayRate(const FamilyRows& f, const sdp::SolverBackend& backend, const sdp::SolverOptions& options,
                      const std::vector<double>& other_mus, FamilyRelaxation* fr) {
  const QProblemInput& in = f.in;
  const double delta = DecayRateDeficit(f);
  const double lv0 = f.c.lambda_V;
  const double mu0 = StartOf(f.p, in);
  double mu_found = mu0;
  auto feasible_at = [&](double lv) {
    std::vector<double> mus = {mu0};
    for (double m : other_mus)
      if (m != mu0) mus.push_back(m);
    for (double m : mus) {
      QProblemInput q = in;
      q.decay_rate = lv;
      SetStart(f.p, &q, m);
      if (SolveQProblem(f.p, q, backend, options).ok()) {
        mu_found = m;
        return true;
      }
    }
    return false;
  };
  double lv = lv0 - delta;
  if (!(lv > 0.0) || !feasible_at(lv)) {
    // Decay rates span decades: bisect the exponent of λ_V 2^e on [−10, 0] (4 steps, a
    // factor ≤ 1.6), once λ_V 2^−10 is known to work; else 0, if that works.
    lv = std::nan("");
    if (feasible_at(lv0 * std::pow(2.0, -10.0))) {
      double lo = -10.0, hi = 0.0;
      for (int it = 0; it < 4; ++it) {
        const double mid = 0.5 * (lo + hi);
        (feasible_at(lv0 * std::pow(2.0, mid)) ? lo : hi) = mid;
      }
      lv = lv0 * std::pow(2.0, lo);
    } else if (feasible_at(0.0)) {
      lv = 0.0;
    }
  }
  fr->setting = "synthesis.decay_rate_per_s";
  if (std::isfinite(lv)) {
    fr->suggested = lv;
    fr->advice = "lower synthesis.decay_rate_per_s to about " + FormatShort(lv) + " 1/s (from " + FormatShort(lv0) +
                 "; re-solved feasible there" +
                 (mu_found != mu0 ? std::string(Iss(f.p) ? ", at alpha = " : ", at mu = ") + FormatShort(mu_found)
                                  : std::string()) +
                 ")";
  } else {
    fr->advice = "no decay rate helps (infeasible at 0 too): the feedback cannot absorb the perception error "
                 "(s, l) with multipliers up to synthesis.multiplier_max; reduce the error (a CNN trained on more "
                 "images or epochs), change the gain (synthesis.gain_schedule, "
                 "synthesis.tracking_bandwidth_rad_s) or raise synthesis.multiplier_max";
  }
}

// The state bound: the funnel's axis that presses hardest on Q_max at the worst node, and the
// rate or attitude room it needs.
void SuggestStateRoom(const FamilyRows& f, FamilyRelaxation* fr) {
  const Scenario& s = f.p.scenario();
  const int w = f.worst->where;
  const double need = f.slack * f.worst->rho;
  Eigen::SelfAdjointEigenSolver<Mat6> es(Mat6(f.in.bound[w] - f.Qnode(w)));
  const Vec6 dir = es.eigenvectors().col(0);
  const double axis2 = dir.dot(f.in.bound[w] * dir);
  const double grow = std::sqrt((axis2 + need) / std::max(axis2, 1e-300));
  if (dir.tail<3>().norm() > dir.head<3>().norm()) {
    fr->setting = "constraints.omega_max_rad_s";
    fr->suggested = grow * s.constraints.omega_max_rad_s;
    fr->advice = "the rate limit binds: raise constraints.omega_max_rad_s to about " + FormatShort(fr->suggested) +
                 " rad/s (from " + FormatShort(s.constraints.omega_max_rad_s) + ")";
  } else {
    fr->setting = "constraints.fov_margin_deg";
    fr->advice = "the field of view binds: the funnel needs about " + FormatShort(grow) +
                 "x the attitude room; lower constraints.fov_margin_deg (now " +
                 FormatShort(s.constraints.fov_margin_deg) + ") or the perception error";
  }
}

// The control bound.  The slack adds sρ to the torque entry (1 − c_i)²R_ii of the fixed gain's
// axis-i row (tag i), or sρ I to the LMI gain's torque block R: axis i needs (u_max' − |ū_i|)² ≥
// u_max² (R_ii + sρ/(1 − c_i)²) (c_i = 0 for the LMI gain) at each node of the row; the physical
// feedback K = K̃ u_max does not change with u_max, and c_i only falls as the room grows.
void SuggestTorque(const FamilyRows& f, FamilyRelaxation* fr) {
  const FunnelProblem& p = f.p;
  const Scenario& s = p.scenario();
  const int nn = p.num_nodes();
  double u_needed = 0.0;
  for (const auto* row : f.rows) {
    const int last = p.fixed_gain() ? std::min(row->where + 1, nn - 1) : row->where;
    for (int k = row->where; k <= last; ++k) {
      const Vec3 u_peak = PeakNominalTorque(p, k);  // R_max's room is from the window's peak |ū_i|
      for (int i = 0; i < 3; ++i) {
        if (p.fixed_gain() && row->tag != i) continue;
        const double shrink = p.fixed_gain() ? f.c.ctrl_shrink[row->where](i) : 1.0;
        const double room = std::sqrt(f.in.R_max[k](i, i) + f.slack * row->rho / shrink);
        u_needed = std::max(u_needed, u_peak[i] + room * s.constraints.u_max_Nm);
      }
    }
  }
  fr->setting = "constraints.u_max_Nm";
  fr->suggested = u_needed;
  fr->advice = "raise constraints.u_max_Nm to about " + FormatShort(u_needed) + " N m (from " +
               FormatShort(s.constraints.u_max_Nm) + ")" +
               (p.fixed_gain() ? ", or lower synthesis.tracking_bandwidth_rad_s" : "");
}

// The exit constraint.  c(deg) is affine in deg (MakeExitConstraint): the budget
// c' = √(c² + sρ) is met at deg' = deg + (c' − c)/(dc/ddeg).
void SuggestPointing(const FamilyRows& f, FamilyRelaxation* fr) {
  const double d0 = f.p.scenario().synthesis.terminal_pointing_deg;
  const double c0 = MakeExitConstraint(f.p, f.in.bound.back(), d0).c;
  const double slope = MakeExitConstraint(f.p, f.in.bound.back(), d0 + 1.0).c - c0;
  fr->setting = "synthesis.terminal_pointing_deg";
  fr->suggested = d0 + (std::sqrt(c0 * c0 + f.slack * f.worst->rho) - c0) / slope;
  fr->advice = "raise synthesis.terminal_pointing_deg to about " + FormatShort(fr->suggested) + " deg (from " +
               FormatShort(d0) + ")";
}

// The family's share of an elastic optimum: where it binds and what its setting would need.
FamilyRelaxation Relaxation(const FunnelProblem& p, const QProblemInput& in, const QProblemConstants& c,
                            const ElasticSolve& e, QConstraintFamily fam, const sdp::SolverBackend& backend,
                            const sdp::SolverOptions& options, const std::vector<double>& other_mus) {
  const auto& syn = p.scenario().synthesis;
  FamilyRows f{p, in, c, e, e.result.GetSolution(e.sink->slack(fam)), WorstRow(e, fam), {}};
  FamilyRelaxation fr;
  fr.family = fam;
  fr.slack = f.slack;
  fr.worst_constraint = f.worst->description;
  // Each row's needed room s ρ; the suggestions take the largest requirement over the rows.
  for (const auto& row : e.sink->rows())
    if (row.family == fam) f.rows.push_back(&row);
  const double slack = f.slack;
  switch (fam) {
    case QConstraintFamily::kDecrease:
      SuggestDecayRate(f, backend, options, other_mus, &fr);
      break;
    case QConstraintFamily::kStateBound:
      SuggestStateRoom(f, &fr);
      break;
    case QConstraintFamily::kControl:
      SuggestTorque(f, &fr);
      break;
    case QConstraintFamily::kGainBound:
      fr.setting = "synthesis.gain_bound";
      fr.suggested = c.k_bar * std::sqrt(1.0 + slack);
      fr.advice = "raise synthesis.gain_bound to about " + FormatShort(fr.suggested) + " (from " + FormatShort(c.k_bar) + ")";
      break;
    case QConstraintFamily::kErrorGain:
      fr.setting = "synthesis.multiplier_max";
      fr.advice = "raise synthesis.multiplier_max or lower synthesis.gain_bound";
      break;
    case QConstraintFamily::kErrorOffset: {
      if (c.iss()) {
        // α − Σβ + sα ≥ 0: the offsets need a budget (1 + s)α, but α also enters the decrease
        // condition's corner, so no value follows from the slack alone.
        fr.setting = "synthesis.offset_budget_per_s";
        fr.advice = "the error offsets l and the interpolation defect exceed the offset budget alpha = " +
                    FormatShort(c.offset_budget) + " 1/s: reduce the error offset l (a better CNN) or try another "
                    "synthesis.offset_budget_per_s";
        break;
      }
      // μλ − Rα + sμ ≥ 0: μ'λ ≥ Rα for μ' = μ(1 + s/λ), λ the row's multiplier.
      const double lambda = e.x0(f.worst->tag);
      fr.setting = "synthesis.mu";
      if (lambda > 1e-9) fr.suggested = c.mu * (1.0 + slack / lambda);
      fr.advice = lambda > 1e-9 ? "raise synthesis.mu to about " + FormatShort(fr.suggested) + " (from " +
                                      FormatShort(c.mu) + "), or reduce the error offset l"
                                : "raise synthesis.mu, or reduce the error offset l";
      break;
    }
    case QConstraintFamily::kMultiplierMax:
      fr.setting = "synthesis.multiplier_max";
      fr.suggested = (1.0 + slack) * syn.multiplier_max;
      fr.advice = "raise synthesis.multiplier_max to about " + FormatShort(fr.suggested) + " (from " +
                  FormatShort(syn.multiplier_max) + ")";
      break;
    case QConstraintFamily::kExit:
      SuggestPointing(f, &fr);
      break;
  }
  return fr;
}

}  // namespace

QProblemDiagnosis DiagnoseQProblem(const FunnelProblem& p, const QProblemInput& input, const sdp::SolverBackend& backend,
                                   const sdp::SolverOptions& options, const std::vector<double>& mu_candidates) {
  QProblemDiagnosis out;
  // 1. Every family relaxed at once (at each μ candidate; the least total slack is kept): which
  // families the cheapest relaxation touches.
  const unsigned all = (1u << kNumQConstraintFamilies) - 1u;
  std::vector<double> mus = mu_candidates;
  if (mus.empty()) mus.push_back(StartOf(p, input));
  QProblemInput in = input;
  QProblemConstants c;
  std::unique_ptr<ElasticSolve> joint;
  double best_total = INFINITY;
  for (const double mu : mus) {
    QProblemInput trial = input;
    SetStart(p, &trial, mu);
    const QProblemConstants ct = ComputeQProblemConstants(p, trial);
    auto e = SolveElastic(p, trial, ct, all, backend, options);
    out.status = std::string(to_string(e->result.status));
    if (!e->result.HasSolution()) continue;
    double total = 0.0;
    for (int f = 0; f < kNumQConstraintFamilies; ++f) {
      const sdp::Variable v = e->sink->slack(static_cast<QConstraintFamily>(f));
      if (v.index >= 0) total += e->result.GetSolution(v);
    }
    if (total < best_total) {
      best_total = total;
      joint = std::move(e);
      in = trial;
      c = ct;
    }
  }
  if (!joint) return out;
  out.status = std::string(to_string(joint->result.status));
  out.solved = true;
  out.mu = c.iss() ? c.offset_budget : c.mu;
  out.total_slack = best_total;
  std::vector<QConstraintFamily> touched;
  for (int f = 0; f < kNumQConstraintFamilies; ++f) {
    const auto fam = static_cast<QConstraintFamily>(f);
    const sdp::Variable v = joint->sink->slack(fam);
    if (v.index >= 0 && joint->result.GetSolution(v) > 1e-5) touched.push_back(fam);
  }
  if (touched.empty()) return out;
  // 2. Each of those families relaxed alone: the ones that restore feasibility by themselves
  // are single causes, and their suggestions are those of docs/theory.md § Infeasibility
  // diagnosis (exact where that section says so).  The least relaxation first.
  if (touched.size() == 1) {
    FamilyRelaxation fr = Relaxation(p, in, c, *joint, touched[0], backend, options, mus);
    fr.alone = true;
    out.needed.push_back(fr);
    return out;
  }
  for (const QConstraintFamily fam : touched) {
    const auto one = SolveElastic(p, in, c, 1u << static_cast<int>(fam), backend, options);
    if (!one->result.HasSolution()) continue;
    FamilyRelaxation fr = Relaxation(p, in, c, *one, fam, backend, options, mus);
    fr.alone = true;
    out.needed.push_back(fr);
  }
  std::sort(out.needed.begin(), out.needed.end(),
            [](const FamilyRelaxation& a, const FamilyRelaxation& b) { return a.slack < b.slack; });
  if (!out.needed.empty()) return out;
  // 3. No single family: report the joint relaxation, largest slack first.
  for (const QConstraintFamily fam : touched) out.needed.push_back(Relaxation(p, in, c, *joint, fam, backend, options, mus));
  std::sort(out.needed.begin(), out.needed.end(),
            [](const FamilyRelaxation& a, const FamilyRelaxation& b) { return a.slack > b.slack; });
  return out;
}

}  // namespace rcvs::funnel
