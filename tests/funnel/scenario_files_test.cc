// The example scenarios of scenarios/ (docs/scenarios.md: a non-isotropic inertia, another relative
// orbit, another field of view, a mesh target with a calibrated distorted camera) work without code
// changes: each parses, its nominal reaches the target, and the funnel synthesis converges and
// passes the dense certificate check.  With the synthetic error profile and a coarser grid, so the
// test stays fast; the full pipelines with the learned error model are measured in
// docs/scenarios.md.
#include <filesystem>
#include <optional>

#include <gtest/gtest.h>

#include "camera/test_cameras.h"
#include "core/scenario.h"
#include "funnel/design_search.h"
#include "funnel/gamma_iteration.h"
#include "sdp/solver.h"
#include "verify/verify.h"

namespace rcvs::funnel {
namespace {

namespace fs = std::filesystem;

// Every required condition holds, the field of view's border-plane proof for every t among them
// (docs/theory.md § State limits for every t).
void ExpectEveryConditionWithTheFieldOfViewProved(const verify::DenseCheckResult& dense) {
  bool fov = false;
  for (const auto& c : dense.conditions) {
    EXPECT_TRUE(c.holds || !c.required) << c.name << " worst " << c.worst << " at " << c.t_worst;
    if (c.name == verify::kFieldOfViewProvedCondition) {
      fov = true;
      EXPECT_TRUE(c.required && c.holds) << c.name << " worst " << c.worst << " deg at " << c.t_worst;
    }
  }
  EXPECT_TRUE(fov);
  EXPECT_TRUE(dense.holds);
}

class ScenarioFile : public ::testing::TestWithParam<std::string> {};

// The default synthesis (gain schedule "auto", the camera-rate hold of the scenario) on the
// synthetic profile and a coarser grid, then the dense check with the field of view proved.
void ExpectItCertifiesWithTheSyntheticProfile(Scenario s) {
  s.horizon.nodes = 11;
  s.synthesis.samples_per_interval = 300;
  s.synthesis.nonlinearity_channel = NonlinearityChannel::kDirect;  // as the family below: one channel per gain schedule
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  EXPECT_LT(nom.samples.back().pointing_error_deg, 1e-6) << "the nominal reaches the target";
  const auto sdpa = sdp::MakeSdpaBackend();
  GammaIterationOptions o;
  o.threads = 2;
  std::optional<FunnelProblem> p;
  const FunnelSynthesis syn = SynthesizeOverChannels(s, nom, errormodel::SyntheticErrorProfile(s, nom), *sdpa, o, &p);
  ASSERT_TRUE(syn.converged) << syn.message;
  std::vector<Mat3> R;
  for (const auto& b : syn.original) R.push_back(b.R_max);
  ExpectEveryConditionWithTheFieldOfViewProved(verify::DenseCertificateCheck(*p, syn.solution, syn.bound, R, 8));
}

TEST_P(ScenarioFile, ParsesAndCertifiesWithTheSyntheticProfile) {
  ExpectItCertifiesWithTheSyntheticProfile(LoadScenario((fs::path(RCVS_SOURCE_DIR) / "scenarios" / (GetParam() + ".toml")).string()));
}

INSTANTIATE_TEST_SUITE_P(Examples, ScenarioFile,
                         ::testing::Values("nonisotropic_inertia", "other_orbit", "narrow_fov", "mesh_target"));

// A camera a user would try (rcvs::testing::WideBarrelCamera: wider than high, barrel distortion).  The
// field-of-view facets come from the border planes, so Q_max is built without a sampling loop that
// could fail, and the proof holds.
TEST(ScenarioCamera, ANarrowVerticalFieldWithBarrelDistortionCertifiesWithTheFieldOfViewProved) {
  Scenario s = DefaultScenario();
  s.camera = rcvs::testing::WideBarrelCamera();
  ASSERT_FALSE(s.Validate().has_value());
  ExpectItCertifiesWithTheSyntheticProfile(s);
}

// The family of scenarios/family/ (docs/scenarios.md § The family) with the default synthesis
// settings — synthesis.gain_schedule "auto", as `rcvs synthesize` runs it; only the direct
// nonlinearity channel, for time — on the synthetic profile and a coarser grid.  The learned-model pipelines of the family are the sweep
// sweeps/family.toml (bench/family.sh).
class FamilyFile : public ::testing::TestWithParam<std::string> {};

TEST_P(FamilyFile, ParsesReachesTheTargetAndCertifiesWithTheDefaultSynthesis) {
  const fs::path path = fs::path(RCVS_SOURCE_DIR) / "scenarios" / "family" / (GetParam() + ".toml");
  Scenario s = LoadScenario(path.string());
  s.horizon.nodes = 11;
  s.synthesis.samples_per_interval = 300;
  s.synthesis.nonlinearity_channel = NonlinearityChannel::kDirect;  // one channel per gain schedule keeps the suite fast
  const guidance::NominalTrajectory nom = guidance::SimulateNominal(s);
  EXPECT_LT(nom.samples.back().pointing_error_deg, 1e-6) << "the nominal reaches the target";
  const auto sdpa = sdp::MakeSdpaBackend();
  GammaIterationOptions o;
  o.threads = 2;
  std::optional<FunnelProblem> p;
  // The default synthesis with its design search (docs/funnel.md § Design search).
  const DesignSearchResult design =
      SynthesizeWithDesignSearch(s, nom, errormodel::SyntheticErrorProfile(s, nom), *sdpa, o, &p);
  const FunnelSynthesis& syn = design.synthesis;
  ASSERT_TRUE(syn.converged) << syn.message << "\n" << design.verdict;
  if (design.attempts.size() == 1) EXPECT_TRUE(design.chosen.empty());  // nothing binds: the search does nothing
  std::vector<Mat3> R;
  for (const auto& b : syn.original) R.push_back(b.R_max);
  const verify::DenseCheckResult dense = verify::DenseCertificateCheck(*p, syn.solution, syn.bound, R, 8);
  ExpectEveryConditionWithTheFieldOfViewProved(dense);
}

INSTANTIATE_TEST_SUITE_P(Family, FamilyFile,
                         ::testing::Values("f01_inertia_2to1", "f02_inertia_products", "f03_offset_2deg", "f04_offset_10deg",
                                           "f05_orbit_close", "f06_orbit_high", "f07_small_sat", "f08_large_sat",
                                           "f09_inertia_offset", "f10_orbit_inertia", "f11_weak_wheel_long",
                                           "f12_offset_12deg", "f13_inertia_2x"));

}  // namespace
}  // namespace rcvs::funnel
