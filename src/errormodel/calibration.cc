#include "errormodel/calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/error.h"
#include "core/json_io.h"
#include "core/io.h"

namespace rcvs::errormodel {

namespace {
// log C(n, i) + i log p + (n − i) log(1 − p), for 0 < p < 1.
double LogBinomialPmf(long i, long n, double log_p, double log_q) {
  return std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) + i * log_p + (n - i) * log_q;
}
// log(eᵃ + eᵇ) without overflow.
double LogAddExp(double a, double b) {
  if (a == -INFINITY) return b;
  if (b == -INFINITY) return a;
  const double m = std::max(a, b);
  return m + std::log1p(std::exp(-std::abs(a - b)));
}
}  // namespace

double BinomialCdf(long k, long n, double p) {
  if (n < 0 || !(p >= 0.0 && p <= 1.0)) {
    throw std::invalid_argument("BinomialCdf: needs n >= 0 and 0 <= p <= 1, got n = " + std::to_string(n) +
                                ", p = " + std::to_string(p));
  }
  if (k < 0) return 0.0;
  if (k >= n) return 1.0;
  if (p == 0.0) return 1.0;
  if (p == 1.0) return 0.0;  // k < n: every trial succeeds
  const double log_p = std::log(p), log_q = std::log1p(-p);
  double log_cdf = -INFINITY;
  for (long i = 0; i <= k; ++i) log_cdf = LogAddExp(log_cdf, LogBinomialPmf(i, n, log_p, log_q));
  return std::min(1.0, std::exp(log_cdf));
}

int AllowedExceedancesUpTo(int n, double alpha, double delta, int j_max) {
  int j = -1;
  // P(Bin ≤ j) increases with j: stop at the first j where it exceeds δ.
  for (int k = 0; k <= std::min(n - 1, j_max) && BinomialCdf(k, n, alpha) <= delta; ++k) j = k;
  return j;
}

int AllowedExceedances(int n, double alpha, double delta) {
  // The i.i.d. statement needs P(Bin(n, α) ≤ j) ≤ δ; S2's equal samples per stamp need in
  // addition j ≤ nα − 1 (Hoeffding 1956, Theorem 4; j = 0 always holds), docs/theory.md.
  return AllowedExceedancesUpTo(n, alpha, delta, std::max(0, static_cast<int>(std::floor(n * alpha - 1.0))));
}

double LeastAttainableAlpha(int n, double delta) { return -std::expm1(std::log(delta) / n); }

double ClopperPearsonUpper(long k, long n, double delta) {
  if (k >= n) return 1.0;
  // P(Bin(n, p) ≤ k) decreases in p from 1 (p = 0) to 0 (p = 1): bisect for the p where it is δ.
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 200 && hi - lo > 1e-15; ++it) {
    const double mid = 0.5 * (lo + hi);
    (BinomialCdf(k, n, mid) > delta ? lo : hi) = mid;
  }
  return hi;
}

std::vector<double> CalibrationScores(const ErrorProfile& p, const std::vector<ErrorSample>& samples) {
  auto ratio = [](double err, double bound) { return bound > 0.0 ? err / bound : (err > 0.0 ? INFINITY : 0.0); };
  std::vector<double> scores;
  scores.reserve(samples.size());
  for (const auto& smp : samples) {
    const size_t k = static_cast<size_t>(smp.stamp);
    const double eta = smp.eta.norm();
    double r = ratio(smp.e.norm(), p.s.at(k) * eta + p.l.at(k));
    if (!p.channels.empty()) {
      const Vec6 e_c = ErrorChannelBasis(p.sigma_nom.at(k)) * smp.e;
      for (int c = 0; c < kNumErrorChannels; ++c) {
        const double err_c = e_c.segment(ErrorChannelFirstRow(c), ErrorChannelSize(c)).norm();
        r = std::max(r, ratio(err_c, p.channels[c].s.at(k) * eta + p.channels[c].l.at(k)));
      }
    }
    scores.push_back(r);
  }
  return scores;
}

double OrderStatistic(std::vector<double> scores, int j) {
  const int n = static_cast<int>(scores.size());
  if (j < 0 || j >= n) {
    throw std::invalid_argument("OrderStatistic: needs 0 <= j < n, got j = " + std::to_string(j) +
                                ", n = " + std::to_string(n));
  }
  // r_(n−j) is the element at 0-based index n − j − 1 of the sorted scores.
  std::nth_element(scores.begin(), scores.begin() + (n - j - 1), scores.end());
  return scores[static_cast<size_t>(n - j - 1)];
}

double CalibrationFactor(std::vector<double> scores, int j) { return std::max(1.0, OrderStatistic(std::move(scores), j)); }

int RequireAttainable(int n, double alpha, double delta) {
  const int j = AllowedExceedances(n, alpha, delta);
  if (j < 0) {
    throw InputError("errmodel.alpha = " + FormatFull(alpha) + ", errmodel.delta = " + FormatFull(delta) +
                     ": not attainable with n = " + std::to_string(n) +
                     " calibration (S2) samples; the least alpha at this delta is " +
                     FormatShort(n > 0 ? LeastAttainableAlpha(n, delta) : 1.0, 4) +
                     " ((1 - alpha)^n <= delta), or add S2 samples (dataset.s2_per_stamp)");
  }
  return j;
}

ErrorCalibration CalibrateErrorModel(ErrorProfile* p, const std::vector<ErrorSample>& held_out, double alpha,
                                     double delta) {
  ErrorCalibration cal;
  cal.alpha = alpha;
  cal.delta = delta;
  cal.n = static_cast<int>(held_out.size());
  cal.allowed_exceedances = RequireAttainable(cal.n, alpha, delta);
  const std::vector<double> scores = CalibrationScores(*p, held_out);
  cal.exceedances_before = static_cast<int>(std::count_if(scores.begin(), scores.end(), [](double r) { return r > 1.0; }));
  cal.factor = CalibrationFactor(scores, cal.allowed_exceedances);
  if (!std::isfinite(cal.factor)) {
    throw RunError("errmodel: calibration: more than " + std::to_string(cal.allowed_exceedances) +
                   " S2 samples have a non-zero error where the fitted bound is 0; no factor scales it to cover them");
  }
  auto scale = [&](std::vector<double>& v) {
    for (double& x : v) x *= cal.factor;
  };
  scale(p->s);
  scale(p->l);
  for (auto& ch : p->channels) {
    scale(ch.s);
    scale(ch.l);
  }
  p->calibration = cal;
  return cal;
}

double PerRunExceedanceBound(int measurements_per_run, double alpha) {
  return std::min(1.0, measurements_per_run * alpha);
}

nlohmann::json ErrorCalibrationToJson(const ErrorCalibration& c) {
  return {{"method", "split conformal on the held-out S2 samples (docs/theory.md, Calibrated error bound)"},
          {"score", "max over the scalar bound and every channel of the observed norm / its bound"},
          {"alpha", c.alpha},
          {"delta", c.delta},
          {"n", c.n},
          {"allowed_exceedances", c.allowed_exceedances},
          {"factor", c.factor},
          {"exceedances_before", c.exceedances_before},
          {"measurements_per_run", c.measurements_per_run},
          {"vision_rate_hz", c.vision_rate_hz},
          {"per_run_bound", c.per_run_bound}};
}

ErrorCalibration ErrorCalibrationFromJson(const nlohmann::json& j, const std::string& where) {
  ErrorCalibration c;
  c.alpha = JsonNumber(j, "alpha", where);
  c.delta = JsonNumber(j, "delta", where);
  c.n = static_cast<int>(JsonInteger(j, "n", where));
  c.allowed_exceedances = static_cast<int>(JsonInteger(j, "allowed_exceedances", where));
  c.factor = JsonNumber(j, "factor", where);
  c.exceedances_before = static_cast<int>(JsonInteger(j, "exceedances_before", where));
  c.measurements_per_run = static_cast<int>(JsonInteger(j, "measurements_per_run", where));
  c.vision_rate_hz = JsonNumber(j, "vision_rate_hz", where);
  c.per_run_bound = JsonNumber(j, "per_run_bound", where);
  return c;
}

}  // namespace rcvs::errormodel
