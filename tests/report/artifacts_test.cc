// The report reads the law the certificate flies: K(t) and the feedback range K(t) Q(t) K(t)ᵀ
// between the nodes equal the certificate's own (funnel::GainAt on the FunnelProblem read back
// from the same funnel.json), for the fixed tracking gain (the held K) and for the LMI gain
// (Y(t) Q(t)⁻¹).  For the fixed gain the range differs from Y(t) Q(t)⁻¹ Y(t)ᵀ between nodes,
// which is what a reader that ignored the gain schedule would draw.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/scenario.h"
#include "errormodel/error_model.h"
#include "funnel/certificate.h"
#include "funnel/gamma_iteration.h"
#include "guidance/nominal.h"
#include "report/internal/artifacts.h"
#include "sdp/solver.h"

// The small certificate of the verify tests: its scenario and per-channel error profile.
#include "../verify/provenance_certificate.h"

namespace rcvs::report::internal {
namespace {

double RelDiff(const MatX& a, const MatX& b) { return (a - b).norm() / std::max(1e-300, b.norm()); }

void ExpectReportLawEqualsCertificate(GainSource gain) {
  Scenario s = verify::testing::SmallScenario();
  s.synthesis.samples_per_interval = 200;
  const guidance::NominalTrajectory nominal = guidance::SimulateNominal(s);
  const errormodel::ErrorProfile errors = verify::testing::Errors(s, nominal);
  const funnel::FunnelProblem p(s, nominal, errors, NonlinearityChannel::kDirect, gain);
  funnel::GammaIterationOptions o;
  o.threads = 2;
  const funnel::FunnelSynthesis syn = funnel::RunGammaIteration(p, *sdp::MakeSdpaBackend(), o);
  ASSERT_TRUE(syn.solution.ok()) << syn.message;
  const nlohmann::json file = nlohmann::json::parse(funnel::FunnelToJson(p, syn, nominal).dump());
  const Funnel report(funnel::FunnelRecordFromJson(file, "funnel.json"));
  const funnel::FunnelCertificate cert = funnel::FunnelCertificateFromJson(s, nominal, errors, file, "funnel.json");
  ASSERT_EQ(report.gain_schedule, gain);
  const Mat6 Dinv = cert.problem->D().inverse();
  const Mat3 Du_inv = cert.problem->Du().inverse();
  double fixed_gain_gap = 0.0;
  for (size_t j = 0; j + 1 < report.t.size(); ++j) {
    for (const double w : {0.25, 0.5, 0.8}) {
      const double t = report.t[j] + w * (report.t[j + 1] - report.t[j]);
      const MatX K = Du_inv * funnel::GainAt(*cert.problem, cert.solution, t) * cert.problem->D();
      const Mat6 Q = Dinv * funnel::QAt(*cert.problem, cert.solution.Q, t) * Dinv;
      EXPECT_LT(RelDiff(report.KAt(t), K), 1e-9) << "t = " << t;
      EXPECT_LT(RelDiff(report.QAt(t), Q), 1e-12) << "t = " << t;
      const Mat3 range = K * Q * K.transpose();
      EXPECT_LT(RelDiff(report.FeedbackRangeAt(t), range), 1e-9) << "t = " << t;
      const MatX Y = Du_inv * funnel::YAt(*cert.problem, cert.solution.Y, t) * Dinv;
      fixed_gain_gap = std::max(fixed_gain_gap, RelDiff(Y * Q.ldlt().solve(Y.transpose()), range));
    }
  }
  if (gain == GainSource::kTracking) {
    EXPECT_GT(fixed_gain_gap, 1e-6) << "Y Q^-1 Y^T would be indistinguishable: the test could not catch it";
  } else {
    EXPECT_LT(fixed_gain_gap, 1e-9) << "for an LMI gain K Q K^T is Y Q^-1 Y^T";
  }
}

TEST(ReportFunnel, TrackingGainBetweenNodesIsTheCertificatesHeldK) { ExpectReportLawEqualsCertificate(GainSource::kTracking); }
TEST(ReportFunnel, LmiGainBetweenNodesIsTheCertificatesYQInverse) { ExpectReportLawEqualsCertificate(GainSource::kLmi); }

}  // namespace
}  // namespace rcvs::report::internal
