// Dependency-free runtime evaluator of an RCVS gain schedule (standard library only, header-only):
//   u(t, y) = ū(t) + K(t) y,   K(t) = Y(t) Q(t)⁻¹,
// with Q(t), Y(t) first-order hold between the nodes of gains.csv (what the funnel certifies) and
// ū(t) linear between the rows of nominal.csv.  y = [σ̂_BN − σ̄_BN; ω̂_BN_B − ω̄_BN_B] (6), u in N·m.
// Between camera frames the certified law does not hold y: it predicts it (docs/theory.md
// § Sampled-data feedback): from the frame's y(t_k), dy/dt = (A(t) + B K(t)) y, A(t) the
// first-order hold of the nodes' A, so u(t) = Control(t, Predict(t_k, y_k, t)).
// Files (docs/export.md): gains.csv has a header row and one row per node with the columns
//   t, Q_11 … Q_66 (row-major, 36), Y_11 … Y_36 (row-major, 18),
// for a fixed-gain funnel (synthesis.gain_schedule = "tracking") K_11 … K_36 (18): then K(t) is
// the first-order hold of those K (what that funnel certifies), not Y(t) Q(t)⁻¹;
// and A_11 … A_66 (the node's ∂f/∂x, 36) and B_11 … B_36 (constant, 18) for Predict.
// Columns are found by name.  nominal.csv is the output of stage nominal (docs/nominal.md;
// columns t, …, u_B_1, u_B_2, u_B_3 are used).
#pragma once

#include <array>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace rcvs {

class GainSchedule {
 public:
  /// Loads both files; throws std::runtime_error naming the file and line on bad input.
  static GainSchedule Load(const std::string& gains_csv, const std::string& nominal_csv) {
    GainSchedule g;
    const auto gains = ReadCsv(gains_csv);
    const int ct = gains.Column("t", gains_csv), cq = gains.Column("Q_11", gains_csv), cy = gains.Column("Y_11", gains_csv);
    const int ck = gains.Find("K_11"), ca = gains.Find("A_11"), cb = gains.Find("B_11");
    if ((ca < 0) != (cb < 0)) throw std::runtime_error(gains_csv + ": A_11 … A_66 and B_11 … B_36 come together");
    auto block = [&](int first, int n, const char* name) {
      if (first + n > static_cast<int>(gains.header.size())) throw std::runtime_error(gains_csv + ": " + name + " block is cut short");
    };
    block(cq, 36, "Q");
    block(cy, 18, "Y");
    if (ck >= 0) block(ck, 18, "K");
    if (ca >= 0) block(ca, 36, "A"), block(cb, 18, "B");
    for (const auto& r : gains.rows) {
      g.t_.push_back(r[ct]);
      std::array<double, 36> q{}, a{};
      std::array<double, 18> y{}, k{};
      for (int i = 0; i < 36; ++i) q[i] = r[cq + i];
      for (int i = 0; i < 18; ++i) y[i] = r[cy + i];
      g.Q_.push_back(q);
      g.Y_.push_back(y);
      if (ck >= 0) {
        for (int i = 0; i < 18; ++i) k[i] = r[ck + i];
        g.K_.push_back(k);
      }
      if (ca >= 0) {
        for (int i = 0; i < 36; ++i) a[i] = r[ca + i];
        g.A_.push_back(a);
        for (int i = 0; i < 18; ++i) g.B_[i] = r[cb + i];  // the same on every row
      }
    }
    const auto nom = ReadCsv(nominal_csv);
    const int cn = nom.Column("t", nominal_csv), cu = nom.Column("u_B_1", nominal_csv);
    for (const auto& r : nom.rows) {
      g.tn_.push_back(r[cn]);
      g.u_.push_back({r[cu], r[cu + 1], r[cu + 2]});
    }
    if (g.t_.size() < 2 || g.tn_.size() < 2) throw std::runtime_error("gain schedule: needs at least 2 nodes and 2 nominal rows");
    return g;
  }

  double t0() const { return t_.front(); }
  double tf() const { return t_.back(); }

  /// ū(t) [N·m], linear between nominal rows (clamped to the horizon).
  std::array<double, 3> NominalTorque(double t) const {
    double s;
    const size_t k = Find(tn_, t, &s);
    std::array<double, 3> u{};
    for (int i = 0; i < 3; ++i) u[i] = (1 - s) * u_[k][i] + s * u_[k + 1][i];
    return u;
  }

  /// K(t) = Y(t) Q(t)⁻¹, or the FOH of the fixed gain (3×6, row-major).
  std::array<double, 18> Gain(double t) const {
    double s;
    const size_t k = Find(t_, t, &s);
    if (!K_.empty()) {
      std::array<double, 18> K{};
      for (int i = 0; i < 18; ++i) K[i] = (1 - s) * K_[k][i] + s * K_[k + 1][i];
      return K;
    }
    double Q[6][6], Y[3][6];
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) Q[i][j] = (1 - s) * Q_[k][6 * i + j] + s * Q_[k + 1][6 * i + j];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 6; ++j) Y[i][j] = (1 - s) * Y_[k][6 * i + j] + s * Y_[k + 1][6 * i + j];
    // Cholesky Q = L Lᵀ, then K = Y Q⁻¹ row by row: solve Q kᵢ = yᵢ (Q symmetric).
    double L[6][6] = {};
    for (int j = 0; j < 6; ++j) {
      double d = Q[j][j];
      for (int p = 0; p < j; ++p) d -= L[j][p] * L[j][p];
      if (!(d > 0)) throw std::runtime_error("gain schedule: Q(t) is not positive definite");
      L[j][j] = std::sqrt(d);
      for (int i = j + 1; i < 6; ++i) {
        double v = Q[i][j];
        for (int p = 0; p < j; ++p) v -= L[i][p] * L[j][p];
        L[i][j] = v / L[j][j];
      }
    }
    std::array<double, 18> K{};
    for (int r = 0; r < 3; ++r) {
      double z[6];
      for (int i = 0; i < 6; ++i) {
        double v = Y[r][i];
        for (int p = 0; p < i; ++p) v -= L[i][p] * z[p];
        z[i] = v / L[i][i];
      }
      for (int i = 5; i >= 0; --i) {
        double v = z[i];
        for (int p = i + 1; p < 6; ++p) v -= L[p][i] * K[6 * r + p];
        K[6 * r + i] = v / L[i][i];
      }
    }
    return K;
  }

  /// u = ū(t) + K(t) y [N·m].
  std::array<double, 3> Control(double t, const std::array<double, 6>& y) const {
    const auto K = Gain(t);
    auto u = NominalTorque(t);
    for (int r = 0; r < 3; ++r)
      for (int i = 0; i < 6; ++i) u[r] += K[6 * r + i] * y[i];
    return u;
  }

  /// Whether gains.csv carries A and B (Predict needs them).
  bool can_predict() const { return !A_.empty(); }

  /// y(t) between frames: the frame's y_k = y(t_k) propagated by dy/dt = (A(t) + B K(t)) y to
  /// t ≥ t_k (RK4, steps of at most max_step_s, within one node interval of A and K at a time);
  /// the certified law applies u(t) = Control(t, Predict(t_k, y_k, t)) until the next frame,
  /// which comes at the latest control_period_s later and at every node time (gains.json).
  std::array<double, 6> Predict(double t_k, const std::array<double, 6>& y_k, double t, double max_step_s = 0.01) const {
    if (!can_predict()) throw std::runtime_error("gain schedule: gains.csv has no A and B columns, so no prediction");
    if (!(t >= t_k)) throw std::runtime_error("gain schedule: Predict needs t >= t_k");
    if (!(max_step_s > 0)) throw std::runtime_error("gain schedule: Predict needs max_step_s > 0");
    std::array<double, 6> y = y_k;
    double at = t_k;
    while (at < t) {
      // Never step across a node: A(t) and K(t) are smooth only within an interval.
      double s;
      const size_t k = Find(t_, at, &s);
      const double end = std::min(t, (at < t_[k + 1]) ? t_[k + 1] : t);
      const int n = std::max(1, static_cast<int>(std::ceil((end - at) / max_step_s - 1e-9)));
      const double h = (end - at) / n;
      for (int i = 0; i < n; ++i) {
        const double a = at + i * h;
        const auto k1 = Rate(a, y);
        const auto k2 = Rate(a + 0.5 * h, Axpy(y, 0.5 * h, k1));
        const auto k3 = Rate(a + 0.5 * h, Axpy(y, 0.5 * h, k2));
        const auto k4 = Rate(a + h, Axpy(y, h, k3));
        for (int j = 0; j < 6; ++j) y[j] += h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
      }
      at = end;
    }
    return y;
  }

 private:
  // (A(t) + B K(t)) y, A(t) the first-order hold of the nodes' A.
  std::array<double, 6> Rate(double t, const std::array<double, 6>& y) const {
    double s;
    const size_t k = Find(t_, t, &s);
    const auto K = Gain(t);
    double Ky[3] = {};
    for (int r = 0; r < 3; ++r)
      for (int i = 0; i < 6; ++i) Ky[r] += K[6 * r + i] * y[i];
    std::array<double, 6> dy{};
    for (int r = 0; r < 6; ++r) {
      for (int i = 0; i < 6; ++i) dy[r] += ((1 - s) * A_[k][6 * r + i] + s * A_[k + 1][6 * r + i]) * y[i];
      for (int i = 0; i < 3; ++i) dy[r] += B_[3 * r + i] * Ky[i];
    }
    return dy;
  }
  static std::array<double, 6> Axpy(const std::array<double, 6>& y, double h, const std::array<double, 6>& k) {
    std::array<double, 6> out{};
    for (int j = 0; j < 6; ++j) out[j] = y[j] + h * k[j];
    return out;
  }
  struct Csv {
    std::vector<std::string> header;
    std::vector<std::vector<double>> rows;
    int Find(const std::string& name) const {
      for (size_t i = 0; i < header.size(); ++i)
        if (header[i] == name) return static_cast<int>(i);
      return -1;
    }
    int Column(const std::string& name, const std::string& file) const {
      const int i = Find(name);
      if (i < 0) throw std::runtime_error(file + ": missing column '" + name + "'");
      return i;
    }
  };
  static Csv ReadCsv(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": cannot open");
    Csv c;
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (line.empty()) continue;
      std::vector<std::string> cells;
      std::stringstream ls(line);
      std::string cell;
      while (std::getline(ls, cell, ',')) cells.push_back(cell);
      if (c.header.empty()) {
        c.header = cells;
        continue;
      }
      if (cells.size() != c.header.size()) throw std::runtime_error(path + ":" + std::to_string(n) + ": wrong number of columns");
      std::vector<double> row;
      for (const auto& s : cells) {
        size_t used = 0;
        double v = 0;
        try {
          v = std::stod(s, &used);
        } catch (...) {
          used = std::string::npos;
        }
        if (used != s.size()) throw std::runtime_error(path + ":" + std::to_string(n) + ": '" + s + "' is not a number");
        row.push_back(v);
      }
      c.rows.push_back(std::move(row));
    }
    return c;
  }
  static size_t Find(const std::vector<double>& t, double x, double* s) {
    if (x <= t.front()) {
      *s = 0;
      return 0;
    }
    if (x >= t.back()) {
      *s = 1;
      return t.size() - 2;
    }
    size_t lo = 0, hi = t.size() - 1;
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (t[mid] <= x ? lo : hi) = mid;
    }
    *s = (x - t[lo]) / (t[lo + 1] - t[lo]);
    return lo;
  }
  std::vector<double> t_, tn_;
  std::vector<std::array<double, 36>> Q_;
  std::vector<std::array<double, 18>> Y_;
  std::vector<std::array<double, 18>> K_;  // fixed-gain funnels only
  std::vector<std::array<double, 36>> A_;  // ∂f/∂x at the nodes (Predict)
  std::array<double, 18> B_{};             // ∂f/∂u, 6×3 row-major (constant)
  std::vector<std::array<double, 3>> u_;
};

}  // namespace rcvs
