// The exported controller against what verify checked (docs/verify.md § The exported controller).
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "verify/provenance.h"

namespace rcvs::verify {

namespace {

constexpr size_t kExportMaxListed = 20;

class ExportComparer {
 public:
  explicit ExportComparer(ExportCheck* out) : out_(out) {}

  // Bit for bit: the writer put these very doubles into the file (17 significant digits round
  // trip), so any difference is an edit or a stale file.
  void Exact(const std::string& name, double file, double verified) {
    ++out_->compared;
    if (file != verified) Miss(name + ": " + FormatFull(file) + " (verified " + FormatFull(verified) + ")");
  }
  void Exact(const std::string& name, const MatX& file, const MatX& verified) {
    if (file.rows() != verified.rows() || file.cols() != verified.cols()) {
      Miss(name + ": " + std::to_string(file.rows()) + "x" + std::to_string(file.cols()) + " (verified " +
           std::to_string(verified.rows()) + "x" + std::to_string(verified.cols()) + ")");
      return;
    }
    for (int i = 0; i < file.rows(); ++i)
      for (int k = 0; k < file.cols(); ++k) {
        const std::string at = file.cols() == 1 ? "[" + std::to_string(i) + "]"
                                                : "_" + std::to_string(i + 1) + std::to_string(k + 1);
        Exact(name + at, file(i, k), verified(i, k));
      }
  }
  void Miss(const std::string& what) {
    ++misses_;
    if (out_->mismatches.size() < kExportMaxListed) out_->mismatches.push_back(what);
  }
  void Finish() {
    if (misses_ > kExportMaxListed) out_->mismatches.push_back("... " + std::to_string(misses_ - kExportMaxListed) + " more");
    out_->holds = misses_ == 0;
  }

 private:
  ExportCheck* out_;
  size_t misses_ = 0;
};

MatX ExportCsvRow(const CsvTable& t, size_t row, const std::string& prefix, int rows, int cols, const std::string& src) {
  MatX M(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int k = 0; k < cols; ++k) {
      const std::string name = prefix + "_" + std::to_string(i + 1) + std::to_string(k + 1);
      M(i, k) = t.rows[row][static_cast<size_t>(t.Column(name, src))];
    }
  return M;
}

// A flat array of numbers as a column (what Vec() writes).
MatX ExportJsonColumn(const nlohmann::json& o, const std::string& key, const std::string& where) {
  const std::vector<double> v = JsonNumbers(o, key, where);
  return Eigen::Map<const VecX>(v.data(), static_cast<Eigen::Index>(v.size()));
}

}  // namespace

ExportCheck CheckExportedController(const funnel::FunnelProblem& p, const nlohmann::json& f,
                                    const guidance::NominalTrajectory& nominal, const std::filesystem::path& run_dir) {
  ExportCheck out;
  ExportComparer cmp(&out);
  const std::string src = "funnel.json";
  cmp.Exact("funnel.json control_period_s", JsonNumber(f, "control_period_s", src), p.control_period());
  // The nominal's fine table (what Python's Funnel.nominal interpolates) against nominal.csv.
  const nlohmann::json& nom = JsonMember(f, "nominal", src);
  const std::vector<double> t_nom = JsonNumbers(nom, "t", src + ": nominal");
  if (t_nom.size() != nominal.samples.size()) {
    cmp.Miss("funnel.json nominal: " + std::to_string(t_nom.size()) + " rows (nominal.csv " +
             std::to_string(nominal.samples.size()) + ")");
  } else {
    const char* keys[] = {"sigma_BN", "omega_BN_B", "u_B"};
    for (const char* key : keys) {
      const MatX v = JsonMatrix(nom, key, static_cast<int>(t_nom.size()), 3, src + ": nominal");
      for (size_t r = 0; r < t_nom.size(); ++r) {
        const auto& s = nominal.samples[r];
        const Vec3& ref = std::string(key) == "sigma_BN" ? s.sigma_BN : std::string(key) == "omega_BN_B" ? s.omega_BN_B : s.u_B;
        cmp.Exact("funnel.json nominal." + std::string(key) + "[" + std::to_string(r) + "]", MatX(v.row(static_cast<Eigen::Index>(r)).transpose()), MatX(ref));
      }
    }
    for (size_t r = 0; r < t_nom.size(); ++r) cmp.Exact("funnel.json nominal.t[" + std::to_string(r) + "]", t_nom[r], nominal.samples[r].t);
  }
  // The nodes: what verify rebuilt from the scenario and nominal.csv, and the gain flown.
  const nlohmann::json& nodes = JsonMember(f, "nodes", src);
  const int n = p.num_nodes();
  std::vector<Mat6> Q(n);
  std::vector<MatX> Y(n), K(n), A(n);
  for (int k = 0; k < n; ++k) {
    const nlohmann::json& o = nodes[static_cast<size_t>(k)];
    const std::string w = "funnel.json nodes[" + std::to_string(k) + "]";
    const funnel::FunnelNode& node = p.nodes()[k];
    Q[k] = JsonMatrix(o, "Q", 6, 6, w);
    Y[k] = JsonMatrix(o, "Y", 3, 6, w);
    K[k] = JsonMatrix(o, "K", 3, 6, w);
    A[k] = JsonMatrix(o, "A", 6, 6, w);
    cmp.Exact(w + ".t", JsonNumber(o, "t", w), node.t);
    cmp.Exact(w + ".sigma_nom", ExportJsonColumn(o, "sigma_nom", w), MatX(node.sigma_nom));
    cmp.Exact(w + ".omega_nom", ExportJsonColumn(o, "omega_nom", w), MatX(node.omega_nom));
    cmp.Exact(w + ".u_nom", ExportJsonColumn(o, "u_nom", w), MatX(node.u_nom));
    cmp.Exact(w + ".A", A[k], MatX(node.A_phys));
    cmp.Exact(w + ".B", JsonMatrix(o, "B", 6, 3, w), MatX(p.B_phys()));
    if (p.fixed_gain()) {
      cmp.Exact(w + ".K", K[k], node.K_fixed_phys);
      // Y is derived (K̃Q̃ in scaled units, then scaled back): equal to K Q up to that rounding.
      const double dev = (Y[k] - K[k] * Q[k]).norm(), scale = K[k].norm() * Q[k].norm();
      ++out.compared;
      if (!(dev <= 1e-12 * scale)) cmp.Miss(w + ".Y: differs from K Q by " + FormatShort(dev / scale) + " of |K||Q|");
    } else {
      cmp.Exact(w + ".K", K[k], MatX(Y[k] * Q[k].inverse()));
    }
  }
  // gains.csv (include/rcvs/gain_schedule.h reads it) repeats the nodes.
  const std::filesystem::path csv_path = run_dir / "gains.csv";
  if (std::filesystem::exists(csv_path)) {
    const CsvTable g = ParseCsv(ReadFile(csv_path, "synthesize"), csv_path.string());
    const std::string cs = csv_path.string();
    if (g.rows.size() != static_cast<size_t>(n)) {
      cmp.Miss("gains.csv: " + std::to_string(g.rows.size()) + " rows (funnel.json " + std::to_string(n) + " nodes)");
    } else {
      for (int k = 0; k < n; ++k) {
        const size_t r = static_cast<size_t>(k);
        const std::string w = "gains.csv row " + std::to_string(k + 1);
        cmp.Exact(w + " t", g.rows[r][static_cast<size_t>(g.Column("t", cs))], p.nodes()[k].t);
        cmp.Exact(w + " Q", ExportCsvRow(g, r, "Q", 6, 6, cs), MatX(Q[k]));
        cmp.Exact(w + " Y", ExportCsvRow(g, r, "Y", 3, 6, cs), Y[k]);
        if (p.fixed_gain()) cmp.Exact(w + " K", ExportCsvRow(g, r, "K", 3, 6, cs), K[k]);
        cmp.Exact(w + " A", ExportCsvRow(g, r, "A", 6, 6, cs), A[k]);
        cmp.Exact(w + " B", ExportCsvRow(g, r, "B", 6, 3, cs), MatX(p.B_phys()));
      }
    }
  }
  // gains.json (the same law with the control period and the scalings).
  const std::filesystem::path json_path = run_dir / "gains.json";
  if (std::filesystem::exists(json_path)) {
    const nlohmann::json g = ReadJsonFile(json_path, "synthesize");
    const std::string gs = "gains.json";
    if (JsonString(g, "gain_schedule", gs) != std::string(EnumName(p.gain_schedule()))) {
      cmp.Miss("gains.json gain_schedule: \"" + JsonString(g, "gain_schedule", gs) + "\" (verified \"" +
               std::string(EnumName(p.gain_schedule())) + "\")");
    }
    cmp.Exact("gains.json control_period_s", JsonNumber(g, "control_period_s", gs), p.control_period());
    cmp.Exact("gains.json B", JsonMatrix(g, "B", 6, 3, gs), MatX(p.B_phys()));
    cmp.Exact("gains.json scaling", ExportJsonColumn(g, "scaling", gs), MatX(p.D().diagonal()));
    cmp.Exact("gains.json control_scaling", ExportJsonColumn(g, "control_scaling", gs), MatX(p.Du().diagonal()));
    const nlohmann::json& gn = JsonMember(g, "nodes", gs);
    if (!gn.is_array() || gn.size() != static_cast<size_t>(n)) {
      cmp.Miss("gains.json nodes: not " + std::to_string(n) + " nodes");
    } else {
      for (int k = 0; k < n; ++k) {
        const nlohmann::json& o = gn[static_cast<size_t>(k)];
        const std::string w = "gains.json nodes[" + std::to_string(k) + "]";
        const funnel::FunnelNode& node = p.nodes()[k];
        Vec6 x;
        x << node.sigma_nom, node.omega_nom;
        cmp.Exact(w + ".t", JsonNumber(o, "t", w), node.t);
        cmp.Exact(w + ".x_nom", ExportJsonColumn(o, "x_nom", w), MatX(x));
        cmp.Exact(w + ".u_nom", ExportJsonColumn(o, "u_nom", w), MatX(node.u_nom));
        cmp.Exact(w + ".K", JsonMatrix(o, "K", 3, 6, w), K[k]);
        cmp.Exact(w + ".Q", JsonMatrix(o, "Q", 6, 6, w), MatX(Q[k]));
        cmp.Exact(w + ".Y", JsonMatrix(o, "Y", 3, 6, w), Y[k]);
        cmp.Exact(w + ".A", JsonMatrix(o, "A", 6, 6, w), A[k]);
      }
    }
  }
  cmp.Finish();
  return out;
}

}  // namespace rcvs::verify
