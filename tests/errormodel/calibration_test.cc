// The split-conformal calibration of the error bound (src/errormodel/calibration.h; docs/theory.md
// § Calibrated error bound).
//  - BinomialCdf against an independent brute-force sum (the pmf recurrence in long double) and
//    hand values computed with Python's exact integers (math.comb, fractions of 10⁻¹⁶);
//    AllowedExceedances against a brute-force search.
//  - The acceptance: a synthetic heavy-tailed error (‖ẽ‖ = κ_k |T₃| × the fitted bound, T₃
//    Student-t with 3 degrees of freedom, κ_k per stamp; the roll channel 0.8 × the scalar bound:
//    the fit is far too tight, ~half the samples exceed it), calibrated on n = 1020 S2-like
//    samples (20 per stamp × 51 stamps, as the dataset draws them).  The true exceedance
//    P(fresh score > c) of a fresh measurement (stamp uniform) is known in closed form; one
//    calibration is also measured on 200 000 fresh samples.  Over 2000 calibration draws the
//    fraction with true exceedance > α must be ≤ δ + 3 binomial standard deviations, and for
//    i.i.d. draws the mean true exceedance must be (j + 1)/(n + 1) (the exact order-statistic
//    mean) within 4 standard errors — a misprinted j (P(Bin ≤ j) ≥ δ) or order statistic
//    (n − j + 1) fails it.
// Seeds are fixed; the stated bands are ≥ 3 standard deviations.
#include "errormodel/calibration.h"

#include <cmath>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "core/scenario.h"

namespace rcvs::errormodel {
namespace {

using ::testing::HasSubstr;

// Σ_{i ≤ k} pmf(i) with pmf(i + 1) = pmf(i) (n − i)/(i + 1) · p/(1 − p), pmf(0) = (1 − p)ⁿ.
long double BruteForceCdf(long k, long n, long double p) {
  long double pmf = std::pow(1.0L - p, static_cast<long double>(n)), sum = 0.0L;
  for (long i = 0; i <= k && i <= n; ++i) {
    sum += pmf;
    pmf *= static_cast<long double>(n - i) / (i + 1) * p / (1.0L - p);
  }
  return sum;
}

TEST(ErrorModelCalibration, BinomialCdfMatchesABruteForceSum) {
  for (long n : {1L, 7L, 50L, 300L, 1020L}) {
    for (double p : {1e-4, 0.01, 0.05, 0.3, 0.5, 0.9}) {
      for (long k = -1; k <= n + 1; k += std::max(1L, n / 25)) {
        const double brute = static_cast<double>(BruteForceCdf(k, n, p));
        EXPECT_NEAR(BinomialCdf(k, n, p), k < 0 ? 0.0 : brute, 1e-12 + 1e-10 * brute) << "n " << n << " p " << p << " k " << k;
      }
    }
  }
  EXPECT_EQ(BinomialCdf(5, 10, 0.0), 1.0);
  EXPECT_EQ(BinomialCdf(9, 10, 1.0), 0.0);
  EXPECT_EQ(BinomialCdf(10, 10, 1.0), 1.0);
  EXPECT_THROW(BinomialCdf(1, 10, 1.5), std::invalid_argument);
}

TEST(ErrorModelCalibration, BinomialCdfAndAllowanceMatchHandValues) {
  // Python: sum(comb(n, i) * p**i * (1 - p)**(n - i) for i in range(j + 1)).
  EXPECT_NEAR(BinomialCdf(0, 1020, 0.01), 3.531006276190355e-05, 1e-15);
  EXPECT_NEAR(BinomialCdf(3, 1020, 0.01), 0.008688867018023728, 1e-13);
  EXPECT_NEAR(BinomialCdf(4, 1020, 0.01), 0.0251700945881284, 1e-13);
  EXPECT_NEAR(BinomialCdf(0, 300, 0.01), 0.04904089407128572, 1e-13);
  EXPECT_NEAR(BinomialCdf(1, 300, 0.01), 0.19764966398427278, 1e-13);
  // n = 1020 (the default S2), α = δ = 0.01: 3 exceedances allowed (P(Bin ≤ 4) = 0.025 > δ).
  EXPECT_EQ(AllowedExceedances(1020, 0.01, 0.01), 3);
  EXPECT_EQ(AllowedExceedances(1020, 0.05, 0.01), 35);
  EXPECT_EQ(AllowedExceedances(1000, 0.01, 0.05), 4);
  // n = 300, α = 0.01: none allowed at δ = 0.05, and δ = 0.01 is not attainable:
  // (1 − α)³⁰⁰ = 0.049 > δ; the least α is 1 − 0.01^(1/300).
  EXPECT_EQ(AllowedExceedances(300, 0.01, 0.05), 0);
  EXPECT_EQ(AllowedExceedances(300, 0.01, 0.01), -1);
  EXPECT_NEAR(LeastAttainableAlpha(300, 0.01), 0.015233347889841875, 1e-15);
  EXPECT_NEAR(LeastAttainableAlpha(1020, 0.01), 0.004504696014758003, 1e-15);
  EXPECT_EQ(AllowedExceedances(1020, 0.005, 0.01), 0);
  // The cap j ≤ nα − 1 of S2's equal samples per stamp: at δ = 0.9 the binomial alone would
  // allow 7 of 100 at α = 0.05.
  EXPECT_EQ(AllowedExceedances(100, 0.05, 0.5), 4);
  EXPECT_EQ(AllowedExceedances(100, 0.05, 0.9), 4);
}

TEST(ErrorModelCalibration, AllowanceIsTheLargestJOfABruteForceSearch) {
  for (int n : {20, 57, 100, 250, 600}) {
    for (double alpha : {0.01, 0.03, 0.1, 0.25}) {
      for (double delta : {0.001, 0.01, 0.05, 0.2}) {
        const int cap = std::max(0, static_cast<int>(std::floor(n * alpha - 1.0)));
        int j = -1;
        for (int k = 0; k <= n; ++k) {
          if (BruteForceCdf(k, n, alpha) <= delta && k <= cap) j = k;
        }
        EXPECT_EQ(AllowedExceedances(n, alpha, delta), j) << "n " << n << " alpha " << alpha << " delta " << delta;
      }
    }
  }
}

TEST(ErrorModelCalibration, ClopperPearsonUpperBoundSolvesTheBinomialTail) {
  for (auto [k, n] : {std::pair{0L, 12500L}, {3L, 100L}, {12L, 12500L}, {99L, 100L}}) {
    const double u = ClopperPearsonUpper(k, n, 0.01);
    EXPECT_NEAR(BinomialCdf(k, n, u), 0.01, 1e-9);
    EXPECT_GT(u, static_cast<double>(k) / n);
  }
  // k = 0: (1 − u)ⁿ = δ.
  EXPECT_NEAR(ClopperPearsonUpper(0, 12500, 0.01), LeastAttainableAlpha(12500, 0.01), 1e-12);
  EXPECT_EQ(ClopperPearsonUpper(100, 100, 0.01), 1.0);
}

// A profile of `stamps` stamps 1 s apart with the scalar bound s‖η̃‖ + l and, optionally, the
// roll channel at 0.8 × the scalar bound (line of sight and rate: the scalar bound).
ErrorProfile SyntheticProfile(int stamps, bool channels, std::mt19937_64& rng) {
  ErrorProfile p;
  p.source = "learned";
  p.r = 0.8;
  std::uniform_real_distribution<double> u(0.05, 0.3);
  for (int k = 0; k < stamps; ++k) {
    p.t.push_back(k);
    p.s.push_back(u(rng));
    p.l.push_back(0.2 * u(rng));
    p.gamma.push_back(0.5 * p.l.back());
  }
  if (channels) {
    p.channels.assign(kNumErrorChannels, ChannelProfile{p.s, p.l});
    for (int k = 0; k < stamps; ++k) {
      p.channels[0].s[k] *= 0.8;
      p.channels[0].l[k] *= 0.8;
      p.sigma_nom.push_back(0.2 * Vec3::Random());
    }
  }
  return p;
}

Vec6 EtaInBall(std::mt19937_64& rng, double r) {
  std::normal_distribution<double> g(0, 1);
  Vec6 v;
  for (int i = 0; i < 6; ++i) v[i] = g(rng);
  return v.normalized() * r * std::uniform_real_distribution<double>(0, 1)(rng);
}

// The heavy-tailed error of the acceptance test: along the roll row of T(σ̄(t_k)) with
// ‖ẽ‖ = κ_k |T₃| (s_k‖η̃‖ + l_k), so its score is κ_k |T₃| / 0.8.
struct HeavyTailedError {
  const ErrorProfile& p;
  std::vector<double> kappa;  // per stamp, in [0.5, 1.5]
  ErrorSample Draw(int k, std::mt19937_64& rng) const {
    std::student_t_distribution<double> t3(3.0);
    ErrorSample smp;
    smp.stamp = k;
    smp.eta = EtaInBall(rng, p.r);
    const Vec6 roll_dir = ErrorChannelBasis(p.sigma_nom[k]).transpose().col(0);
    smp.e = kappa[k] * std::abs(t3(rng)) * (p.s[k] * smp.eta.norm() + p.l[k]) * roll_dir;
    return smp;
  }
  // P(fresh score > c), the stamp uniform: mean_k P(|T₃| > 0.8 c / κ_k), with
  // P(|T₃| > x) = 1 − (2/π)(x/(√3 (1 + x²/3)) + atan(x/√3)).
  double TrueExceedance(double c) const {
    double sum = 0.0;
    for (double kap : kappa) {
      const double x = 0.8 * c / kap;
      sum += 1.0 - (2.0 / M_PI) * (x / (std::sqrt(3.0) * (1.0 + x * x / 3.0)) + std::atan(x / std::sqrt(3.0)));
    }
    return sum / kappa.size();
  }
};

TEST(ErrorModelCalibration, CalibratedBoundExceedsWithProbabilityAlphaAtConfidenceOneMinusDelta) {
  constexpr int kStamps = 51, kPerStamp = 20, kN = kStamps * kPerStamp, kDraws = 2000;
  constexpr double kAlpha = 0.01, kDelta = 0.01;
  std::mt19937_64 rng(20261216);
  const ErrorProfile fit = SyntheticProfile(kStamps, true, rng);
  HeavyTailedError err{fit, {}};
  for (int k = 0; k < kStamps; ++k) err.kappa.push_back(0.5 + static_cast<double>(k) / (kStamps - 1));
  const int j = AllowedExceedances(kN, kAlpha, kDelta);
  ASSERT_EQ(j, 3);

  // One calibration on the dataset's design, measured on 200 000 fresh measurements.
  std::vector<ErrorSample> s2;
  for (int k = 0; k < kStamps; ++k)
    for (int i = 0; i < kPerStamp; ++i) s2.push_back(err.Draw(k, rng));
  ErrorProfile calibrated = fit;
  const ErrorCalibration cal = CalibrateErrorModel(&calibrated, s2, kAlpha, kDelta);
  EXPECT_EQ(cal.n, kN);
  EXPECT_EQ(cal.allowed_exceedances, j);
  EXPECT_GT(cal.exceedances_before, kN / 4);  // the fit is far too tight
  EXPECT_GT(cal.factor, 2.0);
  ASSERT_TRUE(calibrated.calibration.has_value());
  std::vector<ErrorSample> fresh;
  std::uniform_int_distribution<int> stamp(0, kStamps - 1);
  for (int i = 0; i < 200000; ++i) fresh.push_back(err.Draw(stamp(rng), rng));
  const std::vector<double> fresh_scores = CalibrationScores(calibrated, fresh);
  const double measured =
      static_cast<double>(std::count_if(fresh_scores.begin(), fresh_scores.end(), [](double r) { return r > 1.0; })) /
      fresh.size();
  const double band = 3.0 * std::sqrt(kAlpha * (1 - kAlpha) / fresh.size());
  EXPECT_LE(measured, kAlpha + band);
  // The closed form agrees with the measurement (binomial band of the measured rate).
  const double truth = err.TrueExceedance(cal.factor);
  EXPECT_NEAR(measured, truth, 4.0 * std::sqrt(truth * (1 - truth) / fresh.size()) + 1e-6);
  // Exactly j of the calibration samples stay above the calibrated bound (continuous scores).
  const std::vector<double> s2_scores = CalibrationScores(calibrated, s2);
  EXPECT_EQ(std::count_if(s2_scores.begin(), s2_scores.end(), [](double r) { return r > 1.0; }), j);

  // Repeated calibration draws: the dataset's design (20 per stamp) and i.i.d. stamps.
  for (bool iid : {false, true}) {
    int above_alpha = 0;
    double mean_exceedance = 0.0;
    for (int d = 0; d < kDraws; ++d) {
      std::vector<ErrorSample> draw;
      for (int i = 0; i < kN; ++i) draw.push_back(err.Draw(iid ? stamp(rng) : i / kPerStamp, rng));
      ErrorProfile p = fit;
      const double true_exceedance = err.TrueExceedance(CalibrateErrorModel(&p, draw, kAlpha, kDelta).factor);
      above_alpha += true_exceedance > kAlpha;
      mean_exceedance += true_exceedance / kDraws;
    }
    EXPECT_LE(above_alpha, kDraws * kDelta + 3.0 * std::sqrt(kDraws * kDelta * (1 - kDelta))) << (iid ? "iid" : "stratified");
    if (iid) {
      // 1 − F(r_(n−j)) ~ Beta(j + 1, n − j): mean (j + 1)/(n + 1), sd √((j+1)(n−j)/((n+1)²(n+2))).
      const double mean = (j + 1.0) / (kN + 1.0);
      const double se = std::sqrt((j + 1.0) * (kN - j) / ((kN + 1.0) * (kN + 1.0) * (kN + 2.0)) / kDraws);
      EXPECT_NEAR(mean_exceedance, mean, 4.0 * se);
    }
  }
}

// A learned scalar profile at t = 0 and 1 s, r = 0.8.
ErrorProfile TwoStampProfile(std::vector<double> s, std::vector<double> l, std::vector<double> gamma) {
  ErrorProfile p;
  p.source = "learned";
  p.r = 0.8;
  p.t = {0.0, 1.0};
  p.s = std::move(s);
  p.l = std::move(l);
  p.gamma = std::move(gamma);
  return p;
}

TEST(ErrorModelCalibration, FactorIsTheNMinusJthSmallestScore) {
  // Scalar bound 1 everywhere (s = 0, l = 1): the score is ‖ẽ‖.  Scores 1 + i/1000, i = 1..1020,
  // shuffled: r_(n−j) = 1 + (1020 − 3)/1000.
  std::mt19937_64 rng(7);
  ErrorProfile p = TwoStampProfile({0.0, 0.0}, {1.0, 1.0}, {0.0, 0.0});
  std::vector<ErrorSample> s2;
  for (int i = 1; i <= 1020; ++i) {
    ErrorSample smp;
    smp.stamp = i % 2;
    smp.eta = EtaInBall(rng, 0.8);
    smp.e = (1.0 + i / 1000.0) * Vec6::Random().normalized();
    s2.push_back(smp);
  }
  std::shuffle(s2.begin(), s2.end(), rng);
  const ErrorCalibration cal = CalibrateErrorModel(&p, s2, 0.01, 0.01);
  EXPECT_EQ(cal.allowed_exceedances, 3);
  EXPECT_EQ(cal.exceedances_before, 1020);
  EXPECT_NEAR(cal.factor, 2.017, 1e-12);
  EXPECT_NEAR(p.l[0], 2.017, 1e-12);
  EXPECT_NEAR(p.l[1], 2.017, 1e-12);
  EXPECT_EQ(p.s[0], 0.0);
  EXPECT_NEAR(CalibrationFactor({0.5, 3.0, 2.0, 1.5}, 1), 2.0, 0.0);
  EXPECT_NEAR(CalibrationFactor({0.5, 3.0, 2.0, 1.5}, 0), 3.0, 0.0);
  EXPECT_THROW(CalibrationFactor({0.5}, 1), std::invalid_argument);
}

TEST(ErrorModelCalibration, FactorIsExactlyOneWhenTheFitCoversWithRoom) {
  std::mt19937_64 rng(11);
  const ErrorProfile fit = SyntheticProfile(10, true, rng);
  std::vector<ErrorSample> s2;
  for (int i = 0; i < 1000; ++i) {
    ErrorSample smp;
    smp.stamp = i % 10;
    smp.eta = EtaInBall(rng, fit.r);
    // Every channel below half of its bound: roll (0.8 × the scalar) is the tightest.
    smp.e = 0.4 * 0.8 * (fit.s[smp.stamp] * smp.eta.norm() + fit.l[smp.stamp]) * Vec6::Random().normalized();
    s2.push_back(smp);
  }
  ErrorProfile p = fit;
  const ErrorCalibration cal = CalibrateErrorModel(&p, s2, 0.01, 0.01);
  EXPECT_EQ(cal.factor, 1.0);
  EXPECT_EQ(cal.exceedances_before, 0);
  EXPECT_EQ(p.s, fit.s);
  EXPECT_EQ(p.l, fit.l);
  EXPECT_EQ(p.channels[0].l, fit.channels[0].l);
}

TEST(ErrorModelCalibration, ChannelExceedanceCountsInTheScore) {
  // Within the scalar bound but above the roll channel's (0.8 × scalar): the score is the channel's.
  std::mt19937_64 rng(3);
  const ErrorProfile p = SyntheticProfile(2, true, rng);
  ErrorSample smp;
  smp.stamp = 1;
  smp.eta = Vec6::Zero();
  smp.eta[0] = 0.5;
  const Vec6 roll_dir = ErrorChannelBasis(p.sigma_nom[1]).transpose().col(0);
  smp.e = 0.9 * (p.s[1] * 0.5 + p.l[1]) * roll_dir;
  EXPECT_NEAR(CalibrationScores(p, {smp})[0], 0.9 / 0.8, 1e-12);
}

TEST(ErrorModelCalibration, JsonRoundTripsAndAnOldFileHasNoCalibration) {
  ErrorProfile p = TwoStampProfile({0.1, 0.2}, {0.05, 0.06}, {0.01, 0.02});
  ErrorCalibration cal;
  cal.alpha = 0.01;
  cal.delta = 0.02;
  cal.n = 1020;
  cal.allowed_exceedances = 3;
  cal.factor = 1.0625;
  cal.exceedances_before = 6;
  cal.measurements_per_run = 250;
  cal.vision_rate_hz = 5.0;
  cal.per_run_bound = 1.0;
  p.calibration = cal;
  CoverageReport cov;
  cov.samples = cov.covered = 1;
  cov.fraction = 1.0;
  nlohmann::json j = ErrorModelToJson(p, cov, ErrorModelOptions{});
  EXPECT_EQ(j.at("format"), "rcvs.error_model/1");
  ASSERT_TRUE(j.contains("calibration"));
  const ErrorProfile back = ErrorModelFromJson(nlohmann::json::parse(j.dump()), "error_model.json");
  ASSERT_TRUE(back.calibration.has_value());
  const ErrorCalibration& b = *back.calibration;
  EXPECT_EQ(b.alpha, cal.alpha);
  EXPECT_EQ(b.delta, cal.delta);
  EXPECT_EQ(b.n, cal.n);
  EXPECT_EQ(b.allowed_exceedances, cal.allowed_exceedances);
  EXPECT_EQ(b.factor, cal.factor);
  EXPECT_EQ(b.exceedances_before, cal.exceedances_before);
  EXPECT_EQ(b.measurements_per_run, cal.measurements_per_run);
  EXPECT_EQ(b.vision_rate_hz, cal.vision_rate_hz);
  EXPECT_EQ(b.per_run_bound, cal.per_run_bound);
  // A file written before the calibration: read as it is, calibration absent.
  j.erase("calibration");
  const ErrorProfile old = ErrorModelFromJson(j, "old.json");
  EXPECT_FALSE(old.calibration.has_value());
  EXPECT_EQ(old.s, p.s);
  EXPECT_EQ(old.l, p.l);
  // A malformed calibration is an InputError naming the file.
  nlohmann::json bad = ErrorModelToJson(p, cov, ErrorModelOptions{});
  bad["calibration"].erase("factor");
  try {
    ErrorModelFromJson(bad, "bad.json");
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("bad.json: "));
    EXPECT_THAT(std::string(e.what()), HasSubstr("factor"));
  }
}

std::string InputErrorMessage(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError";
  return "";
}

TEST(ErrorModelCalibration, BadAlphaOrDeltaIsAnInputErrorNamingTheField) {
  for (const char* v : {"0", "1", "-0.1", "1.5"}) {
    const std::string a = InputErrorMessage([&] { ParseScenario(std::string("[errmodel]\nalpha = ") + v + "\n", "s.toml"); });
    EXPECT_THAT(a, HasSubstr("errmodel.alpha: out of range"));
    EXPECT_EQ(a.find('\n'), std::string::npos);
    const std::string d = InputErrorMessage([&] { ParseScenario(std::string("[errmodel]\ndelta = ") + v + "\n", "s.toml"); });
    EXPECT_THAT(d, HasSubstr("errmodel.delta: out of range"));
  }
  EXPECT_NO_THROW(ParseScenario("[errmodel]\nalpha = 0.05\ndelta = 0.001\n", "s.toml"));
  // Not attainable with n samples: the message names both fields and the least alpha.
  std::mt19937_64 rng(5);
  ErrorProfile p = SyntheticProfile(3, false, rng);
  std::vector<ErrorSample> s2(300);
  for (int i = 0; i < 300; ++i) s2[i].stamp = i % 3;
  const std::string m = InputErrorMessage([&] { CalibrateErrorModel(&p, s2, 0.01, 0.01); });
  EXPECT_THAT(m, HasSubstr("errmodel.alpha = 0.01, errmodel.delta = 0.01: not attainable with n = 300"));
  EXPECT_THAT(m, HasSubstr("the least alpha at this delta is 0.01523"));
  EXPECT_EQ(m.find('\n'), std::string::npos);
  EXPECT_FALSE(p.calibration.has_value());
}

}  // namespace
}  // namespace rcvs::errormodel
