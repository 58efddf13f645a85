#include "errormodel/error_profile.h"

#include <algorithm>
#include <cmath>

namespace rcvs {

namespace {
double MaxOver(const std::vector<double>& t, const std::vector<double>& v, double t0, double t1) {
  double m = 0.0;
  const size_t n = t.size();
  for (size_t i = 0; i < n; ++i) {
    const bool inside = t[i] >= t0 && t[i] <= t1;
    const bool left_neighbour = i + 1 < n && t[i] < t0 && t[i + 1] > t0;
    const bool right_neighbour = i > 0 && t[i] > t1 && t[i - 1] < t1;
    if (inside || left_neighbour || right_neighbour) m = std::max(m, v[i]);
  }
  return m;
}
}  // namespace

double ErrorProfile::MaxSlope(double t0, double t1) const { return MaxOver(t, s, t0, t1); }
double ErrorProfile::MaxOffset(double t0, double t1) const { return MaxOver(t, l, t0, t1); }

ErrorProfile ErrorProfile::Uniform() const {
  ErrorProfile u = *this;
  const double smax = s.empty() ? 0.0 : *std::max_element(s.begin(), s.end());
  const double lmax = l.empty() ? 0.0 : *std::max_element(l.begin(), l.end());
  std::fill(u.s.begin(), u.s.end(), smax);
  std::fill(u.l.begin(), u.l.end(), lmax);
  for (size_t i = 0; i < u.gamma.size(); ++i) u.gamma[i] = std::max(0.0, lmax - u.r * smax);
  u.source = source + "+uniform";
  return u;
}

std::optional<std::string> ErrorProfile::Validate() const {
  if (t.size() < 2) return std::string("error model: needs at least 2 time stamps");
  if (s.size() != t.size() || l.size() != t.size() || gamma.size() != t.size()) {
    return std::string("error model: t, s, gamma and l must have the same length");
  }
  for (size_t i = 0; i < t.size(); ++i) {
    if (i > 0 && !(t[i] > t[i - 1])) return "error model: t[" + std::to_string(i) + "] is not increasing";
    if (!(std::isfinite(s[i]) && s[i] >= 0)) return "error model: s[" + std::to_string(i) + "] must be finite and >= 0";
    if (!(std::isfinite(l[i]) && l[i] >= 0)) return "error model: l[" + std::to_string(i) + "] must be finite and >= 0";
    if (!(std::isfinite(gamma[i]) && gamma[i] >= 0)) return "error model: gamma[" + std::to_string(i) + "] must be finite and >= 0";
  }
  if (!(r > 0)) return std::string("error model: r must be > 0");
  return std::nullopt;
}

ErrorProfile SyntheticErrorProfile(const Scenario& sc, const NominalTrajectory& nominal) {
  ErrorProfile p;
  p.source = "synthetic";
  p.r = sc.scaling.safe_set_radius;
  const auto& cfg = sc.synthetic_error;
  for (const auto& row : nominal.samples) {
    const double k = std::pow(row.r_BT_H.norm() / cfg.range_ref_m, cfg.range_exponent);
    p.t.push_back(row.t);
    p.s.push_back(cfg.s0 * k);
    p.l.push_back(cfg.l0 * k);
    p.gamma.push_back(std::max(0.0, cfg.l0 * k - p.r * cfg.s0 * k));
  }
  return p;
}

}  // namespace rcvs
