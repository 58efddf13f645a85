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

MatX Funnel::KAt(double tt) const {
  double w;
  const int j = Interval(tt, &w);
  return funnel::HeldGain(gain_schedule, K[j], K[j + 1], Y[j], Y[j + 1], Q[j], Q[j + 1], w);
}

Mat3 Funnel::RAt(double tt) const {
  double w;
  const int j = Interval(tt, &w);
  return FirstOrderHold(R_max[j], R_max[j + 1], w);
}

Mat3 Funnel::FeedbackRangeAt(double tt) const {
  const MatX Kt = KAt(tt);
  return Kt * QAt(tt) * Kt.transpose();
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

/// campaign → runs, in file order (verify::McTrajectoriesFromCsv reads and checks the file).
Trajectories LoadTrajectories(const fs::path& p) {
  Trajectories out;
  for (const verify::MonteCarloResult& c : verify::McTrajectoriesFromCsv(ReadFile(p, "mc_trajectories.csv"), p.string())) {
    auto& runs = out[c.campaign];
    for (const verify::McTrajectorySample& s : c.trajectories) {
      if (runs.empty() || runs.back().run != s.run) runs.push_back(McRun{s.run, {}, {}, {}});
      runs.back().t.push_back(s.t);
      runs.back().eta.push_back(s.eta);
      runs.back().u.push_back(s.u_B);
    }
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
  if (!verify::JudgedFunnel(in.verify, run_dir / "funnel.json")) {
    // A verdict on another file (a re-synthesis after verify, or verify interrupted) is no
    // verdict on this one.
    in.verify.certified = in.verify.passed = false;
    in.notes.push_back("verify.json judged another funnel.json than the one here (its funnel_json_hash differs or is "
                       "absent): the certificate is shown as NOT verified; run `rcvs verify`.");
  }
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
  if (in.verify.Campaign("vision") == nullptr) {
    in.notes.push_back("verify.json has no 'vision' campaign (verify ran with verify.vision_runs = 0): only the "
                       "model-error Monte Carlo is shown.");
  }
  const fs::path em_path = run_dir / "error_model.json";
  if (fs::exists(em_path)) {
    errormodel::ErrorModelRecord em = errormodel::ReadErrorModelRecord(em_path);
    in.learned = std::move(em.profile);
    in.method = em.method();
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
    for (const auto& r : errormodel::ReadErrorSamplesCsv(samples_csv)) {
      in.error_samples.push_back({r.split == 1, r.t, r.eta_norm, r.e_norm, r.bound});
    }
  }
  return in;
}

}  // namespace rcvs::report::internal
