#include "errormodel/error_profile.h"

#include <algorithm>
#include <cmath>

#include "core/stamp_cells.h"
#include "dynamics/mrp.h"

namespace rcvs::errormodel {

const char* ErrorChannelName(int c) {
  static const char* names[kNumErrorChannels] = {"roll", "line_of_sight", "rate"};
  return names[c];
}
int ErrorChannelFirstRow(int c) { return c == 0 ? 0 : (c == 1 ? 1 : 3); }
int ErrorChannelSize(int c) { return c == 0 ? 1 : (c == 1 ? 2 : 3); }

Mat6 ErrorChannelBasis(const Vec3& sigma_nom) {
  Mat6 T = Mat6::Identity();
  T.topLeftCorner<3, 3>() = dynamics::MrpBMatrix(sigma_nom).transpose() / (1.0 + sigma_nom.squaredNorm());
  return T;
}

namespace {
double MaxOver(const std::vector<double>& t, const std::vector<double>& v, double t0, double t1) {
  double m = 0.0;
  for (size_t i = 0; i < t.size(); ++i)
    if (StampCellMeets(t, i, t0, t1)) m = std::max(m, v[i]);
  return m;
}
}  // namespace

double ErrorProfile::MaxSlope(double t0, double t1) const { return MaxOver(t, s, t0, t1); }
double ErrorProfile::MaxOffset(double t0, double t1) const { return MaxOver(t, l, t0, t1); }
double ErrorProfile::MaxChannelSlope(int c, double t0, double t1) const {
  return channels.empty() ? MaxSlope(t0, t1) : MaxOver(t, channels.at(c).s, t0, t1);
}
double ErrorProfile::MaxChannelOffset(int c, double t0, double t1) const {
  return channels.empty() ? MaxOffset(t0, t1) : MaxOver(t, channels.at(c).l, t0, t1);
}

std::vector<ChannelProfile> ErrorProfile::ChannelsOrScalar() const {
  if (!channels.empty()) return channels;
  return std::vector<ChannelProfile>(kNumErrorChannels, ChannelProfile{s, l});
}

ErrorProfile ErrorProfile::Uniform() const {
  ErrorProfile u = *this;
  const double smax = s.empty() ? 0.0 : *std::max_element(s.begin(), s.end());
  const double lmax = l.empty() ? 0.0 : *std::max_element(l.begin(), l.end());
  std::fill(u.s.begin(), u.s.end(), smax);
  std::fill(u.l.begin(), u.l.end(), lmax);
  for (size_t i = 0; i < u.gamma.size(); ++i) u.gamma[i] = std::max(0.0, lmax - u.r * smax);
  for (auto& ch : u.channels) {
    const double cs = ch.s.empty() ? 0.0 : *std::max_element(ch.s.begin(), ch.s.end());
    const double cl = ch.l.empty() ? 0.0 : *std::max_element(ch.l.begin(), ch.l.end());
    std::fill(ch.s.begin(), ch.s.end(), cs);
    std::fill(ch.l.begin(), ch.l.end(), cl);
  }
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
  if (!channels.empty()) {
    if (channels.size() != static_cast<size_t>(kNumErrorChannels)) return std::string("error model: channels must have 3 entries");
    if (sigma_nom.size() != t.size()) return std::string("error model: sigma_nom must have one entry per stamp");
    for (int c = 0; c < kNumErrorChannels; ++c) {
      const auto& ch = channels[c];
      const std::string w = std::string("error model: channels.") + ErrorChannelName(c);
      if (ch.s.size() != t.size() || ch.l.size() != t.size()) return w + ": s and l must have one value per stamp";
      for (size_t i = 0; i < t.size(); ++i) {
        if (!(std::isfinite(ch.s[i]) && ch.s[i] >= 0 && std::isfinite(ch.l[i]) && ch.l[i] >= 0)) {
          return w + ": s[" + std::to_string(i) + "], l[" + std::to_string(i) + "] must be finite and >= 0";
        }
      }
    }
  }
  return std::nullopt;
}

ErrorProfile SyntheticErrorProfile(const Scenario& sc, const guidance::NominalTrajectory& nominal) {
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

}  // namespace rcvs::errormodel
