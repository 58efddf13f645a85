// The error-model computation on a synthetic perception map with a known slope and offset:
// e(η, t) = A_t η + c_t with ‖A_t‖₂ = slope(t), ‖c_t‖ = offset(t).
#include "errormodel/error_model.h"

#include <random>

#include <gtest/gtest.h>

#include "core/error.h"

namespace rcvs::errormodel {
namespace {

struct SyntheticMap {
  std::vector<Mat6> A;
  std::vector<Vec6> c;
  std::vector<double> slope, offset;
  SyntheticMap(int n, std::mt19937_64& rng) {
    std::uniform_real_distribution<double> u(0.05, 0.5);
    for (int k = 0; k < n; ++k) {
      const Mat6 R = Eigen::HouseholderQR<Mat6>(Mat6::Random()).householderQ();
      Vec6 sv = Vec6::Random().cwiseAbs();
      sv /= sv.maxCoeff();
      const double sl = u(rng), of = 0.1 * u(rng);
      A.push_back(sl * R * sv.asDiagonal() * R.transpose());
      c.push_back(of * Vec6::Random().normalized());
      slope.push_back(sl);
      offset.push_back(of);
    }
  }
  ErrorSample At(int k, const Vec6& eta) const { return {k, eta, A[k] * eta + c[k]}; }
};

Vec6 InBall(std::mt19937_64& rng, double r) {
  std::normal_distribution<double> n(0, 1);
  Vec6 v;
  for (int i = 0; i < 6; ++i) v[i] = n(rng);
  return v.normalized() * r * std::pow(std::uniform_real_distribution<double>(0, 1)(rng), 1.0 / 6);
}

/// Stamps 2.5 s apart; per stamp the nominal sample, 100 S1 and 200 S2 samples in the unit ball.
struct Samples {
  std::vector<double> stamps;
  std::vector<ErrorSample> s0, s1, s2;
};
Samples DrawSamples(const SyntheticMap& map, int n, std::mt19937_64& rng) {
  Samples out;
  for (int k = 0; k < n; ++k) {
    out.stamps.push_back(2.5 * k);
    out.s0.push_back(map.At(k, Vec6::Zero()));
    for (int i = 0; i < 100; ++i) out.s1.push_back(map.At(k, InBall(rng, 1.0)));
    for (int i = 0; i < 200; ++i) out.s2.push_back(map.At(k, InBall(rng, 1.0)));
  }
  return out;
}

TEST(ErrorModel, RecoversTheKnownSlopeAndOffsetAndCoversHeldOutSamples) {
  std::mt19937_64 rng(42);
  const int n = 20;
  const SyntheticMap map(n, rng);
  const Samples smp = DrawSamples(map, n, rng);
  const auto& [stamps, s0, s1, s2] = smp;
  ErrorModelOptions opt;
  opt.r = 1.0;
  opt.slope_safety = 1.2;
  const ErrorProfile p = BuildErrorModel(stamps, s0, s1, opt);
  for (int k = 0; k < n; ++k) {
    EXPECT_NEAR(p.gamma[k], map.offset[k], 1e-12);
    // Sampled slopes never exceed the true slope; 100 samples reach most of it.
    EXPECT_LE(p.s[k], 1.2 * map.slope[k] * (1 + 1e-12));
    EXPECT_GE(p.s[k], 1.2 * 0.5 * map.slope[k]);
    EXPECT_NEAR(p.l[k], p.s[k] + p.gamma[k], 1e-15);
  }
  const CoverageReport c = Coverage(p, s2);
  EXPECT_EQ(c.samples, n * 200);
  EXPECT_GE(c.fraction, 0.99);
  EXPECT_EQ(static_cast<int>(c.violations.size()), c.samples - c.covered);
  // With the true slope (safety 1 would under-estimate it) and offset the bound is exact: 100 %.
  ErrorProfile exact = p;
  for (int k = 0; k < n; ++k) {
    exact.s[k] = map.slope[k];
    exact.l[k] = map.slope[k] + map.offset[k];
  }
  EXPECT_EQ(Coverage(exact, s2).fraction, 1.0);
}

// The Lipschitz slopes come only from samples at ‖η̃‖ ≥ slope_min_radius · r: a tiny deviation
// with a noise-sized error difference would otherwise set s.
TEST(ErrorModel, LipschitzSlopesIgnoreSamplesInsideTheMinimumRadius) {
  const std::vector<double> stamps = {0.0};
  const std::vector<ErrorSample> s0 = {{0, Vec6::Zero(), Vec6::Zero()}};
  Vec6 near = Vec6::Zero(), far = Vec6::Zero(), e_near = Vec6::Zero(), e_far = Vec6::Zero();
  near[0] = 0.1;    // at 0.1 r: slope 0.05 / 0.1 = 0.5
  e_near[0] = 0.05;
  far[1] = 0.8;     // at 0.8 r: slope 0.08 / 0.8 = 0.1
  e_far[1] = 0.08;
  const std::vector<ErrorSample> s1 = {{0, near, e_near}, {0, far, e_far}};
  ErrorModelOptions opt;
  opt.r = 1.0;
  opt.slope_safety = 1.0;
  EXPECT_NEAR(BuildErrorModel(stamps, s0, s1, opt).s[0], 0.5, 1e-15);
  opt.slope_min_radius = 0.5;
  EXPECT_NEAR(BuildErrorModel(stamps, s0, s1, opt).s[0], 0.1, 1e-15);
  opt.slope_min_radius = 0.8;  // the boundary itself counts
  EXPECT_NEAR(BuildErrorModel(stamps, s0, s1, opt).s[0], 0.1, 1e-15);
}

// Stamps at t = 0 and 1 s, r = 1, γ = 0.
ErrorProfile TwoStampProfile(std::vector<double> s, std::vector<double> l) {
  ErrorProfile p;
  p.r = 1.0;
  p.t = {0.0, 1.0};
  p.s = std::move(s);
  p.gamma = {0.0, 0.0};
  p.l = std::move(l);
  return p;
}

TEST(ErrorModel, CoverageListsEveryViolation) {
  const ErrorProfile p = TwoStampProfile({0.1, 0.1}, {0.1, 0.1});
  std::vector<ErrorSample> held = {{0, Vec6::Zero(), Vec6::Constant(1.0)}, {1, Vec6::Zero(), Vec6::Zero()}};
  const CoverageReport c = Coverage(p, held);
  EXPECT_EQ(c.covered, 1);
  ASSERT_EQ(c.violations.size(), 1u);
  EXPECT_NE(c.violations[0].find("stamp 0"), std::string::npos);
}

TEST(ErrorModel, ReaderNamesTheMissingOrMistypedField) {
  const nlohmann::json good = ErrorModelToJson(TwoStampProfile({0.1, 0.2}, {0.08, 0.16}), {}, ErrorModelOptions{});
  auto message = [](const nlohmann::json& j) -> std::string {
    try {
      ErrorModelFromJson(j, "runs/x/error_model.json");
    } catch (const InputError& e) {
      return e.what();
    }
    return "no InputError";
  };
  nlohmann::json j = good;
  j["stamps"][1].erase("l");
  EXPECT_EQ(message(j), "runs/x/error_model.json: stamps[1].l: missing");
  j = good;
  j["r"] = "one";
  EXPECT_EQ(message(j), "runs/x/error_model.json: r: not a number");
  j = good;
  j["format"] = "rcvs.error_model/0";
  EXPECT_EQ(message(j).rfind("runs/x/error_model.json: format is \"rcvs.error_model/0\"", 0), 0u);
}

TEST(ErrorModel, JsonRoundTrip) {
  ErrorProfile p;
  p.r = 0.7;
  p.t = {0.0, 2.0, 4.0};
  p.s = {0.1, 0.2, 0.15};
  p.gamma = {0.01, 0.02, 0.03};
  p.l = {0.08, 0.16, 0.135};
  const auto j = nlohmann::json::parse(ErrorModelToJson(p, {}, ErrorModelOptions{}).dump());
  const ErrorProfile q = ErrorModelFromJson(j, "test");
  EXPECT_EQ(q.t, p.t);
  EXPECT_EQ(q.s, p.s);
  EXPECT_EQ(q.l, p.l);
  EXPECT_EQ(q.r, p.r);
  EXPECT_DOUBLE_EQ(j["uniform"]["s"].get<double>(), 0.2);
  nlohmann::json bad = j;
  bad["format"] = "x";
  EXPECT_THROW(ErrorModelFromJson(bad, "test"), InputError);
}

// Closed-form optimum: points on the line b = s* a + l* over a ∈ [0, 1] (plus points below it)
// are covered by (s, l) only if l ≥ l* and s + l ≥ s* + l*, so s·ρ + l with 0 < ρ < 1 is
// minimised exactly at (s*, l*).
TEST(ErrorModelEnvelope, RecoversALineExactly) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> a = {0.0, 1.0}, b = {0.1, 0.4};
  for (int i = 0; i < 200; ++i) {
    const double ai = u(rng);
    a.push_back(ai);
    b.push_back((0.3 * ai + 0.1) * (i % 2 ? 1.0 : u(rng)));
  }
  const AffineBound f = TightestAffineBound(a, b, 0.5);
  EXPECT_NEAR(f.s, 0.3, 1e-12);
  EXPECT_NEAR(f.l, 0.1, 1e-12);
}

TEST(ErrorModelEnvelope, ConstantErrorGivesZeroSlope) {
  // A state-independent error magnitude, with the nominal sample at η = 0 (as BuildErrorModel has).
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> a = {0.0}, b = {0.05};
  for (int i = 0; i < 100; ++i) {
    a.push_back(0.5 + 0.5 * u(rng));
    b.push_back(0.05);
  }
  const AffineBound f = TightestAffineBound(a, b, 0.5);
  EXPECT_EQ(f.s, 0.0);
  EXPECT_EQ(f.l, 0.05);
}

// Random point clouds: the fit covers every point, and no s on a fine grid (with its smallest
// covering l) has a smaller objective.
TEST(ErrorModelEnvelope, IsFeasibleAndOptimalOnRandomClouds) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 50; ++trial) {
    const int n = 5 + trial;
    std::vector<double> a(n), b(n);
    const double slope = 0.5 * u(rng);
    for (int i = 0; i < n; ++i) {
      a[i] = u(rng);
      b[i] = slope * a[i] + 0.1 * u(rng) * u(rng);
    }
    const double rho = u(rng);
    const AffineBound f = TightestAffineBound(a, b, rho);
    ASSERT_GE(f.s, 0.0);
    for (int i = 0; i < n; ++i) EXPECT_LE(b[i], f.s * a[i] + f.l + 1e-12);
    const double best = f.s * rho + f.l;
    for (int g = 0; g <= 2000; ++g) {
      const double s = g * 1e-3;
      double l = 0;
      for (int i = 0; i < n; ++i) l = std::max(l, b[i] - s * a[i]);
      EXPECT_GE(s * rho + l, best - 1e-12) << "trial " << trial << " s " << s;
    }
  }
}

// On the synthetic map: the envelope covers its own samples (safety ≥ 1) and S2, and at the
// reference radius it is never looser than the Lipschitz construction (which is one of the
// affine bounds it chooses from).
TEST(ErrorModelEnvelope, CoversHeldOutSamplesAndIsTighterThanLipschitz) {
  std::mt19937_64 rng(42);
  const int n = 10;
  const SyntheticMap map(n, rng);
  const Samples smp = DrawSamples(map, n, rng);
  const auto& [stamps, s0, s1, s2] = smp;
  ErrorModelOptions env;
  env.method = ErrorModelMethod::kEnvelope;
  env.r = 1.0;
  env.slope_safety = 1.0;
  env.envelope_weight = 0.5;
  ErrorModelOptions lip = env;
  lip.method = ErrorModelMethod::kLipschitz;
  const ErrorProfile pe = BuildErrorModel(stamps, s0, s1, env);
  const ErrorProfile pl = BuildErrorModel(stamps, s0, s1, lip);
  EXPECT_EQ(Coverage(pe, s1).fraction, 1.0);
  for (int k = 0; k < n; ++k) {
    EXPECT_NEAR(pe.gamma[k], map.offset[k], 1e-12);
    EXPECT_LE(pe.s[k] * 0.5 + pe.l[k], pl.s[k] * 0.5 + pl.l[k] + 1e-12) << "stamp " << k;
  }
  env.slope_safety = 1.2;
  EXPECT_GE(Coverage(BuildErrorModel(stamps, s0, s1, env), s2).fraction, 0.99);
  EXPECT_EQ(ParseEnum<ErrorModelMethod>("envelope", "errmodel.method"), ErrorModelMethod::kEnvelope);
  EXPECT_THROW(ParseEnum<ErrorModelMethod>("max", "errmodel.method"), InputError);
}

}  // namespace
}  // namespace rcvs::errormodel
