#include "report/internal/artifacts.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/io.h"
#include "errormodel/error_model.h"
#include "report/internal/format.h"
#include "core/interp.h"

namespace rcvs::report::internal {

namespace fs = std::filesystem;

// ---- funnel.json, funnel_uniform.json --------------------------------------------------------------

int Funnel::Interval(double tt, double* w) const {
  const int n = static_cast<int>(t.size());
  int j = static_cast<int>(std::upper_bound(t.begin(), t.end(), tt) - t.begin()) - 1;
  j = std::clamp(j, 0, n - 2);
  *w = std::clamp((tt - t[j]) / (t[j + 1] - t[j]), 0.0, 1.0);
  return j;
}

Mat6 Funnel::QAt(double tt) const {
  double w;
  const int j = Interval(tt, &w);
  return FirstOrderHold(Q[j], Q[j + 1], w);
}

MatX Funnel::YAt(double tt) const {
  double w;
  const int j = Interval(tt, &w);
  return FirstOrderHold(Y[j], Y[j + 1], w);
}

Mat3 Funnel::RAt(double tt) const {
  double w;
  const int j = Interval(tt, &w);
  return FirstOrderHold(R_max[j], R_max[j + 1], w);
}

Mat3 Funnel::FeedbackRangeAt(double tt) const {
  const Mat6 Qt = QAt(tt);
  const MatX Yt = YAt(tt);
  return Yt * Qt.ldlt().solve(Yt.transpose());
}

Funnel LoadFunnel(const fs::path& p, bool allow_infeasible) { return Funnel(funnel::ReadFunnelRecord(p, allow_infeasible)); }

std::string EntryVolumeRatioText(const Funnel& funnel, const Funnel& uniform) {
  // The uniform baseline may be infeasible (funnel_uniform.json converged = false, no nodes): the
  // state-dependent model then certifies where one s, one l for the whole horizon does not.
  if (uniform.converged && uniform.HasNodes()) return Fmt("%.4f", funnel.EntryVolume() / uniform.EntryVolume());
  if (uniform.HasNodes()) return Fmt("%.4f", funnel.EntryVolume() / uniform.EntryVolume()) + " (baseline not converged)";
  return "uniform baseline infeasible";
}

// ---- mc_trajectories.csv ---------------------------------------------------------------------------

/// campaign → runs, in file order.  Throws InputError "<file>:<line>: ..." on a malformed row.
Trajectories LoadTrajectories(const fs::path& p) {
  Trajectories out;
  std::istringstream in(ReadFile(p, "mc_trajectories.csv"));
  std::string line;
  int lineno = 0;
  // The 13 columns the figures read; files from verify since the state-limit record carry 4 more
  // (omega_BN_B_1..3, off_boresight_deg) after them.
  const std::string header = "campaign,run,t,eta_1,eta_2,eta_3,eta_4,eta_5,eta_6,u_B_1,u_B_2,u_B_3,V";
  const std::string header_limits = header + ",omega_BN_B_1,omega_BN_B_2,omega_BN_B_3,off_boresight_deg";
  size_t fields = 13;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (lineno == 1) {
      if (line != header && line != header_limits) {
        throw InputError(p.string() + ":1: expected the header '" + header_limits + "' (or its first 13 columns)");
      }
      fields = line == header ? 13 : 17;
      continue;
    }
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) cells.push_back(c);
    if (cells.size() != fields) {
      throw InputError(p.string() + ":" + std::to_string(lineno) + ": expected " + std::to_string(fields) + " fields, got " +
                       std::to_string(cells.size()));
    }
    double v[12];
    for (int i = 0; i < 12; ++i) {
      char* end = nullptr;
      v[i] = std::strtod(cells[i + 1].c_str(), &end);
      if (end == cells[i + 1].c_str() || *end != '\0' || !std::isfinite(v[i])) {
        throw InputError(p.string() + ":" + std::to_string(lineno) + ": field " + std::to_string(i + 2) + " ('" +
                         cells[i + 1] + "') is not a finite number");
      }
    }
    auto& runs = out[cells[0]];
    const int id = static_cast<int>(v[0]);
    if (runs.empty() || runs.back().run != id) runs.push_back(McRun{id, {}, {}, {}});
    runs.back().t.push_back(v[1]);
    runs.back().eta.push_back((Vec6() << v[2], v[3], v[4], v[5], v[6], v[7]).finished());
    runs.back().u.push_back(Vec3(v[8], v[9], v[10]));
  }
  return out;
}

// ---- all of them -------------------------------------------------------------------------------

ReportInputs LoadReportInputs(const fs::path& run_dir) {
  ReportInputs in;
  // Required.
  in.nominal = guidance::ReadNominalCsv(run_dir / "nominal.csv");
  in.funnel = LoadFunnel(run_dir / "funnel.json");
  in.uniform = LoadFunnel(run_dir / "funnel_uniform.json", /*allow_infeasible=*/true);
  in.verify = verify::ReadVerifyRecord(run_dir / "verify.json");
  in.gains = funnel::ReadGainsRecord(run_dir / "gains.json");
  if (in.funnel.history.empty()) {
    throw InputError(in.funnel.path + ": kappa_history: empty (the gamma-iteration recorded no iteration)");
  }

  // Optional.
  const fs::path traj_path = run_dir / "mc_trajectories.csv";
  if (fs::exists(traj_path)) {
    in.trajectories = LoadTrajectories(traj_path);
  } else {
    in.notes.push_back("mc_trajectories.csv is absent (written by `rcvs verify` since the report stage exists): "
                       "Figs. 7a/7b show the funnel without Monte Carlo trajectories. Re-run `rcvs verify --force`.");
  }
  if (!in.monte_carlo().contains("vision")) {
    in.notes.push_back("verify.json has no 'vision' campaign (verify ran with verify.vision_runs = 0): only the "
                       "model-error Monte Carlo is shown.");
  }
  const fs::path em_path = run_dir / "error_model.json";
  if (fs::exists(em_path)) {
    errormodel::ErrorModelRecord em = errormodel::ReadErrorModelRecord(em_path);
    in.learned = std::move(em.profile);
    in.method = em.method;
    if (in.funnel.error_model != "learned") {
      const std::string used = in.funnel.error_model.empty() ? std::string("a profile it does not record")
                                                             : "the " + in.funnel.error_model + " profile";
      in.notes.push_back("error_model.json is present but funnel.json was synthesized with " + used +
                         " (synthesis.error_model): Fig. 6 shows the learned model, the funnels do not use it.");
    }
  } else {
    in.notes.push_back("error_model.json is absent (no learned perception error model yet): Fig. 6 shows the synthetic "
                       "profile of [synthetic_error] that the synthesis used (" +
                       (in.funnel.error_model.empty() ? std::string("funnel.json records no error_model")
                                                      : "funnel.json error_model = \"" + in.funnel.error_model + "\"") +
                       ").");
  }
  // Per-sample errors of the learned model (error_samples.csv of rcvs errmodel), when present.
  const fs::path samples_csv = run_dir / "error_samples.csv";
  if (in.learned && fs::exists(samples_csv)) {
    const CsvTable tab = ParseCsv(ReadFile(samples_csv, "error_samples.csv"), samples_csv.string());
    const int cs = tab.Column("split", "error_samples.csv"), ct = tab.Column("t", "error_samples.csv"),
              ce = tab.Column("eta_norm", "error_samples.csv"), cn = tab.Column("e_norm", "error_samples.csv"),
              cb = tab.Column("bound", "error_samples.csv");
    for (const auto& r : tab.rows) in.error_samples.push_back({r[cs] == 1, r[ct], r[ce], r[cn], r[cb]});
  }
  return in;
}

}  // namespace rcvs::report::internal
