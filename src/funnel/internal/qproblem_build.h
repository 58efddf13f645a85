// The Q-problem's builders (qproblem_build.cc) as the solve loop (qproblem.cc) and the
// infeasibility diagnosis (diagnosis.cc) use them: every constraint goes through a sink, which
// adds it as posed or, for the diagnosis, with its family's slack.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "funnel/diagnosis.h"
#include "funnel/problem.h"
#include "funnel/qproblem.h"
#include "sdp/program.h"

namespace rcvs::funnel::internal {

// Where the Q-problem's constraints go.  Normally straight into the Program.  For the
// infeasibility diagnosis (DiagnoseQProblem) every constraint of a relaxable family f becomes
// M + s_f ρ N ⪰ 0 (an LP row e + s_f ρ ≥ 0): s_f ≥ 0 is one dimensionless slack per family, ρ
// the constraint's own scale and N the identity on the block the family's setting moves; the
// cost is Σ_f s_f and the objective log det is left out.
class ConstraintSink {
 public:
  struct Row {
    QConstraintFamily family;
    bool lmi = true;
    int index = -1;   // LmiId or LinearConstraintId
    double rho = 1.0;
    std::string description;
    int where = 0;    // node k (node constraints) or interval j (interval constraints)
    int tag = -1;     // decrease rows: 0 start, 1 end, 2 cross term; error offset rows: λ̃'s index;
                      // control rows of the fixed gain: the torque axis
  };
  /// `relax`: bit f set ⟺ family f gets a slack (0: the Q-problem as posed).
  ConstraintSink(sdp::Program* prog, unsigned relax) : prog_(prog), relax_(relax) {}
  sdp::Program* prog() const { return prog_; }
  bool elastic() const { return relax_ != 0; }

  void Lmi(QConstraintFamily f, const sdp::AffineMatrix& M, const std::string& desc, double rho, int where, int first = 0,
           int size = -1, int tag = -1) {
    if (!Relaxed(f)) {
      prog_->AddLmi(M, desc);
      return;
    }
    if (size < 0) size = M.rows() - first;
    MatX N = MatX::Zero(M.rows(), M.rows());
    N.block(first, first, size, size).setIdentity();
    const sdp::LmiId id = prog_->AddLmi(M + sdp::ScaleConstant(sdp::AffineExpr(Slack(f)), rho * N), desc);
    rows_.push_back({f, true, id.index, rho, desc, where, tag});
  }
  void Linear(QConstraintFamily f, const sdp::AffineExpr& e, const std::string& desc, double rho, int where, int tag = -1) {
    if (!Relaxed(f)) {
      prog_->AddLinearInequality(e, desc);
      return;
    }
    const sdp::LinearConstraintId id = prog_->AddLinearInequality(e + rho * sdp::AffineExpr(Slack(f)), desc);
    rows_.push_back({f, false, id.index, rho, desc, where, tag});
  }
  void HardLmi(const sdp::AffineMatrix& M, const std::string& desc) { prog_->AddLmi(M, desc); }
  void HardLinear(const sdp::AffineExpr& e, const std::string& desc) { prog_->AddLinearInequality(e, desc); }

  const std::vector<Row>& rows() const { return rows_; }
  /// The slack variable of family f (index −1 if the family has no constraint).
  sdp::Variable slack(QConstraintFamily f) const { return slack_[static_cast<int>(f)]; }

 private:
  sdp::Variable Slack(QConstraintFamily f) {
    sdp::Variable& v = slack_[static_cast<int>(f)];
    if (v.index < 0) {
      v = prog_->NewScalarVariable(std::string("slack of ") + to_string(f));
      prog_->AddLinearInequality(sdp::AffineExpr(v), "slack >= 0");
      prog_->AddLinearCost(sdp::AffineExpr(v));
    }
    return v;
  }
  bool Relaxed(QConstraintFamily f) const { return (relax_ >> static_cast<int>(f)) & 1u; }
  sdp::Program* prog_;
  unsigned relax_;
  std::vector<Row> rows_;
  std::array<sdp::Variable, kNumQConstraintFamilies> slack_{};
};

/// Either builder (fixed gain or LMI gain, as `problem` has it), into `sink`; the variables'
/// vectors are cleared first, and only those of the builder that ran are filled.
void BuildInto(const FunnelProblem& problem, const QProblemInput& input, const QProblemConstants& c, ConstraintSink& sink,
               std::vector<sdp::SymmetricVariable>* Q, std::vector<sdp::MatrixVariable>* Y,
               std::vector<LmiGainMultiplierVariables>* mult, std::vector<FixedGainMultiplierVariables>* fixed_mult);

}  // namespace rcvs::funnel::internal
