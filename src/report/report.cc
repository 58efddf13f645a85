#include "report/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "dynamics/mrp.h"
#include "errormodel/error_model.h"
#include "errormodel/error_profile.h"
#include "guidance/nominal.h"
#include "guidance/pointing.h"
#include "render/camera.h"
#include "render/renderer.h"
#include "report/gnuplot.h"
#include "report/internal/html.h"

namespace rcvs::report {

namespace fs = std::filesystem;
using nlohmann::json;

std::optional<std::string> ReportOptions::Validate() const {
  if (threads < 1 || threads > 256) return "ReportOptions::threads = " + std::to_string(threads) + ". Violated: 1 <= threads <= 256";
  const int n = static_cast<int>(std::lround(std::sqrt(static_cast<double>(render_spp))));
  if (render_spp != 0 && (render_spp < 1 || n * n != render_spp)) {
    return "ReportOptions::render_spp = " + std::to_string(render_spp) + ". Violated: 0 or a perfect square >= 1";
  }
  return std::nullopt;
}

const std::vector<std::string>& FigureStems() {
  static const std::vector<std::string> stems = {
      "fig3_sample_images", "fig5_camera_frame", "fig6_error_profile", "fig7a_funnel_states",
      "fig7b_control",      "fig8_gamma_iteration", "fig_funnel_vs_uniform", "fig9_pointing_error"};
  return stems;
}

std::vector<std::string> ReportArtifacts() {
  std::vector<std::string> a = {"report/report.html"};
  for (const auto& s : FigureStems()) {
    a.push_back("report/" + s + ".png");
    a.push_back("report/" + s + ".svg");
  }
  return a;
}

namespace {

// ---- reading the artifacts (every failure names the file and the field) -------------------

json LoadJson(const fs::path& p, const std::string& writer) {
  if (!fs::exists(p)) throw InputError(p.string() + ": missing (written by `rcvs " + writer + "`; run it first)");
  try {
    return json::parse(ReadFile(p, p.filename().string()));
  } catch (const json::exception& e) {
    throw InputError(p.string() + ": not valid JSON (" + std::string(e.what()) + ")");
  }
}

const json& Field(const json& j, const std::string& key, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) throw InputError(where + ": missing field '" + key + "'");
  return j.at(key);
}

double Num(const json& j, const std::string& key, const std::string& where) {
  const json& v = Field(j, key, where);
  if (!v.is_number() || !std::isfinite(v.get<double>())) throw InputError(where + "." + key + ": not a finite number");
  return v.get<double>();
}

bool Bool(const json& j, const std::string& key, const std::string& where) {
  const json& v = Field(j, key, where);
  if (!v.is_boolean()) throw InputError(where + "." + key + ": not true/false");
  return v.get<bool>();
}

MatX Matrix(const json& j, const std::string& key, int rows, int cols, const std::string& where) {
  const json& v = Field(j, key, where);
  const std::string name = where + "." + key;
  if (!v.is_array() || static_cast<int>(v.size()) != rows) {
    throw InputError(name + ": expected a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix");
  }
  MatX m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    if (!v[i].is_array() || static_cast<int>(v[i].size()) != cols) {
      throw InputError(name + ": expected a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix");
    }
    for (int k = 0; k < cols; ++k) {
      if (!v[i][k].is_number() || !std::isfinite(v[i][k].get<double>())) {
        throw InputError(name + "[" + std::to_string(i) + "][" + std::to_string(k) + "]: not a finite number");
      }
      m(i, k) = v[i][k].get<double>();
    }
  }
  return m;
}

/// The parts of funnel.json / funnel_uniform.json the report draws.
struct Funnel {
  std::string path;
  bool converged = false;
  std::string message, error_model;
  double r = 0, mu = 0, lambda_V = 0, k_bar = 0;
  std::vector<double> t, s, l, gamma;
  std::vector<Mat6> Q, Q_max;
  std::vector<MatX> Y;  // 3×6
  std::vector<Mat3> R_max;
  json kappa_history = json::array();
  json solver = json::object();

  int Interval(double tt, double* w) const {
    const int n = static_cast<int>(t.size());
    int j = static_cast<int>(std::upper_bound(t.begin(), t.end(), tt) - t.begin()) - 1;
    j = std::clamp(j, 0, n - 2);
    *w = std::clamp((tt - t[j]) / (t[j + 1] - t[j]), 0.0, 1.0);
    return j;
  }
  Mat6 QAt(double tt) const {
    double w;
    const int j = Interval(tt, &w);
    return (1 - w) * Q[j] + w * Q[j + 1];
  }
  MatX YAt(double tt) const {
    double w;
    const int j = Interval(tt, &w);
    return (1 - w) * Y[j] + w * Y[j + 1];
  }
  Mat3 RAt(double tt) const {
    double w;
    const int j = Interval(tt, &w);
    return (1 - w) * R_max[j] + w * R_max[j + 1];
  }
  bool HasNodes() const { return !t.empty(); }
  double EntryVolume() const { return std::pow(std::max(Q[0].determinant(), 0.0), 1.0 / 6.0); }
};

/// allow_infeasible: the uniform baseline's file may record a failed synthesis (converged = false,
/// no nodes, uniform_s / uniform_l); the result then has no nodes.
Funnel LoadFunnel(const fs::path& p, bool allow_infeasible = false) {
  const json j = LoadJson(p, "synthesize");
  const std::string f = p.filename().string();
  Funnel fu;
  fu.path = p.string();
  if (Field(j, "format", f) != "rcvs.funnel/1") throw InputError(f + ".format: expected \"rcvs.funnel/1\"");
  fu.converged = Bool(j, "converged", f);
  fu.message = Field(j, "message", f).is_string() ? j["message"].get<std::string>() : "";
  fu.error_model = Field(j, "error_model", f).is_string() ? j["error_model"].get<std::string>() : "?";
  if (allow_infeasible && !fu.converged && j.contains("nodes") && j["nodes"].is_array() && j["nodes"].empty()) {
    return fu;
  }
  fu.r = Num(j, "safe_set_radius", f);
  fu.mu = Num(j, "mu", f);
  fu.lambda_V = Num(j, "lambda_V", f);
  fu.k_bar = Num(j, "k_bar", f);
  fu.kappa_history = Field(j, "kappa_history", f);
  if (!fu.kappa_history.is_array()) throw InputError(f + ".kappa_history: not an array");
  fu.solver = Field(j, "solver", f);
  const json& nodes = Field(j, "nodes", f);
  if (!nodes.is_array() || nodes.size() < 2) throw InputError(f + ".nodes: expected at least two nodes");
  for (size_t k = 0; k < nodes.size(); ++k) {
    const std::string w = f + ".nodes[" + std::to_string(k) + "]";
    const json& n = nodes[k];
    fu.t.push_back(Num(n, "t", w));
    if (k > 0 && !(fu.t[k] > fu.t[k - 1])) throw InputError(w + ".t: node times must increase");
    fu.Q.push_back(Matrix(n, "Q", 6, 6, w));
    fu.Q_max.push_back(Matrix(n, "Q_max", 6, 6, w));
    fu.Y.push_back(Matrix(n, "Y", 3, 6, w));
    fu.R_max.push_back(Matrix(n, "R_max", 3, 3, w));
    fu.s.push_back(Num(n, "s", w));
    fu.l.push_back(Num(n, "l", w));
    fu.gamma.push_back(Num(n, "gamma", w));
    if (Eigen::LLT<Mat6>(fu.Q.back()).info() != Eigen::Success) throw InputError(w + ".Q: not positive definite");
  }
  return fu;
}

/// One kept Monte Carlo run (mc_trajectories.csv).
struct McRun {
  int run = 0;
  std::vector<double> t;
  std::vector<Vec6> eta;
  std::vector<Vec3> u;
};

/// campaign → runs, in file order.  Throws InputError "<file>:<line>: ..." on a malformed row.
std::map<std::string, std::vector<McRun>> LoadTrajectories(const fs::path& p) {
  std::map<std::string, std::vector<McRun>> out;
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

std::string Fmt(const char* f, double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, x);
  return buf;
}

/// Text for a gnuplot enhanced-mode string: '_', '^', '{', '}', '@', '&', '~' printed literally.
std::string Literal(const std::string& t) {
  std::string out;
  for (char c : t) {
    if (c == '_' || c == '^' || c == '{' || c == '}' || c == '@' || c == '&' || c == '~') out += '\\';
    out += c;
  }
  return out;
}

std::string Pct(double x) { return Fmt("%.1f %%", 100.0 * x); }

const char* kStateLabel[6] = {"σ_1 [-]", "σ_2 [-]", "σ_3 [-]",
                              "ω_1 [rad/s]", "ω_2 [rad/s]", "ω_3 [rad/s]"};
const char* kStateName[6] = {"sigma_BN_1", "sigma_BN_2", "sigma_BN_3", "omega_BN_B_1", "omega_BN_B_2", "omega_BN_B_3"};
const char* kCampaignColor[2] = {"#4a6fa5", "#e07b00"};  // model, vision (or any second set)

std::string Common() {
  return "set encoding utf8\nset grid lc rgb '#dddddd'\nset border lc rgb '#444444'\nset key top right font ',8' samplen 2\n"
         "set format y '%g'\n";
}

}  // namespace

ReportResult WriteReport(const Scenario& scenario, const fs::path& run_dir, const ReportOptions& options) {
  Stopwatch clock;
  if (auto err = options.Validate()) throw std::invalid_argument(*err);
  ReportResult result;
  internal::HtmlPage page;

  // ---- required artifacts --------------------------------------------------------------------
  const fs::path nominal_csv = run_dir / "nominal.csv";
  if (!fs::exists(nominal_csv)) throw InputError(nominal_csv.string() + ": missing (written by `rcvs nominal`; run it first)");
  const NominalTrajectory nominal =
      NominalFromCsv(ParseCsv(ReadFile(nominal_csv, "nominal.csv"), nominal_csv.string()), nominal_csv.string());
  if (nominal.samples.size() < 2) throw InputError(nominal_csv.string() + ": fewer than two rows");
  const Funnel funnel = LoadFunnel(run_dir / "funnel.json");
  const Funnel uniform = LoadFunnel(run_dir / "funnel_uniform.json", /*allow_infeasible=*/true);
  const fs::path verify_path = run_dir / "verify.json";
  const json verify = LoadJson(verify_path, "verify");
  const json gains = LoadJson(run_dir / "gains.json", "synthesize");
  const bool certified = Bool(verify, "certified", "verify.json");
  const json& mc_all = Field(verify, "monte_carlo", "verify.json");
  if (!mc_all.is_object()) throw InputError("verify.json.monte_carlo: not an object");

  // ---- optional artifacts ----------------------------------------------------------------------
  std::map<std::string, std::vector<McRun>> trajectories;
  const fs::path traj_path = run_dir / "mc_trajectories.csv";
  if (fs::exists(traj_path)) {
    trajectories = LoadTrajectories(traj_path);
  } else {
    page.notes.push_back("mc_trajectories.csv is absent (written by `rcvs verify` since the report stage exists): "
                         "Figs. 7a/7b show the funnel without Monte Carlo trajectories. Re-run `rcvs verify --force`.");
  }
  if (!mc_all.contains("vision")) {
    page.notes.push_back("verify.json has no 'vision' campaign (verify ran with verify.vision_runs = 0): only the "
                         "model-error Monte Carlo is shown.");
  }
  const fs::path em_path = run_dir / "error_model.json";
  std::optional<ErrorProfile> learned;
  std::string method;  // error_model.json "method" (absent in files before the envelope fit: lipschitz)
  if (fs::exists(em_path)) {
    try {
      const json em = json::parse(ReadFile(em_path, "error_model.json"));
      learned = ErrorModelFromJson(em, em_path.string());
      method = em.value("method", std::string("lipschitz"));
    } catch (const json::exception& e) {
      throw InputError(em_path.string() + ": not valid JSON (" + std::string(e.what()) + ")");
    }
    if (funnel.error_model != "learned") {
      page.notes.push_back("error_model.json is present but funnel.json was synthesized with the " + funnel.error_model +
                           " profile (synthesis.error_model): Fig. 6 shows the learned model, the funnels do not use it.");
    }
  } else {
    page.notes.push_back("error_model.json is absent (no learned perception error model yet): Fig. 6 shows the synthetic "
                         "profile of [synthetic_error] that the synthesis used (funnel.json error_model = \"" +
                         funnel.error_model + "\").");
  }

  const fs::path out_dir = run_dir / "report";
  fs::create_directories(out_dir);
  // A page from an earlier run must not survive a failed redraw looking current.
  fs::remove(out_dir / "report.html");
  GnuplotSession gp(options.gnuplot);
  Progress progress("report: figures", static_cast<std::int64_t>(FigureStems().size()));
  int done = 0;
  const double T0 = nominal.samples.front().t, T = nominal.samples.back().t;
  const NominalInterpolator interp(nominal, scenario.ego.inertia_kg_m2);
  const render::PinholeCamera cam = render::PinholeCamera::FromConfig(scenario.camera);
  const double u_max = scenario.constraints.u_max_Nm;
  const PointingGuidance guidance(scenario);

  auto add_figure = [&](const std::string& stem, const std::string& title, const std::string& caption,
                        const std::string& body, int w, int h) {
    gp.Render(stem, body, w, h, out_dir);
    page.figures.push_back({stem, title, caption, ReadFile(out_dir / (stem + ".svg"), stem + ".svg")});
    result.figures.push_back(stem);
    progress.Update(++done);
  };

  // ---- Fig. 3: sample rendered images at t0, T/2, T ------------------------------------------
  {
    Stopwatch rc;
    render::RenderOptions ro = render::RenderOptions::FromScenario(scenario, options.threads);
    if (options.render_spp != 0) ro.samples_per_pixel = options.render_spp;
    const render::Renderer renderer(scenario, ro);
    std::string top, bottom;
    const std::string axes = "set xrange [-0.5:" + std::to_string(cam.width_px) + "-0.5]\nset yrange [" +
                             std::to_string(cam.height_px) + "-0.5:-0.5]\n";
    const double times[3] = {T0, 0.5 * (T0 + T), T};
    for (int i = 0; i < 3; ++i) {
      const double t = times[i];
      size_t k = 0;
      while (k + 2 < nominal.samples.size() && nominal.samples[k + 1].t < t) ++k;
      const auto& a = nominal.samples[k];
      const auto& b = nominal.samples[k + 1];
      const double w = std::clamp((t - a.t) / (b.t - a.t), 0.0, 1.0);
      render::RenderPose pose;
      pose.t = t;
      pose.sigma_BN = interp.State(t).head<3>();
      pose.r_BT_H = (1.0 - w) * a.r_BT_H + w * b.r_BT_H;
      const render::Image img = renderer.Render(pose);
      std::string text;
      text.reserve(static_cast<size_t>(img.width) * img.height * 20);
      for (int v = 0; v < img.height; ++v) {
        for (int u = 0; u < img.width; ++u) {
          text += std::to_string(u) + " " + std::to_string(v) + " " + std::to_string(img.at(u, v, 0)) + " " +
                  std::to_string(img.at(u, v, 1)) + " " + std::to_string(img.at(u, v, 2)) + "\n";
        }
      }
      const std::string file = gp.DataText("image" + std::to_string(i) + ".dat", text);
      top += "set title " + GnuplotQuote(Fmt("t = %.1f s", t) + Fmt(", range %.1f m", pose.r_BT_H.norm()) +
                                         Fmt(", mean %.2f DN", img.MeanGray())) +
             "\n" + axes + "plot " + file + " using 1:2:3:4:5 with rgbimage\n";
      // Zoom on the target (its projected centre), brightness stretched so its brightest pixel is 255.
      const auto uv = cam.Project(MrpToDcm(pose.sigma_BN) * guidance.LineOfSightN(t));
      const double half = std::max(8.0, std::round(0.125 * cam.width_px));
      const double cu = uv ? std::clamp((*uv)[0], half, cam.width_px - half) : 0.5 * cam.width_px;
      const double cv = uv ? std::clamp((*uv)[1], half, cam.height_px - half) : 0.5 * cam.height_px;
      int peak = 0;
      for (int v = std::max(0, static_cast<int>(cv - half)); v < std::min(img.height, static_cast<int>(cv + half)); ++v)
        for (int u = std::max(0, static_cast<int>(cu - half)); u < std::min(img.width, static_cast<int>(cu + half)); ++u)
          for (int c = 0; c < 3; ++c) peak = std::max(peak, static_cast<int>(img.at(u, v, c)));
      const double gain = std::clamp(peak > 0 ? 255.0 / peak : 1.0, 1.0, 64.0);
      const std::string g = FormatFull(gain);
      auto ch = [&](int col) {
        std::string c = "$";
        c += std::to_string(col);
        std::string e = "(";
        e += c + "*" + g + " > 255 ? 255 : " + c + "*" + g + ")";
        return e;
      };
      bottom += "set title " + GnuplotQuote(Fmt("target, zoom %.0fx", 0.5 * cam.width_px / half) + Fmt(", brightness x%.1f", gain)) +
                "\nset xrange [" + FormatFull(cu - half - 0.5) + ":" + FormatFull(cu + half - 0.5) + "]\nset yrange [" +
                FormatFull(cv + half - 0.5) + ":" + FormatFull(cv - half - 0.5) + "]\nplot " + file + " using 1:2:" + ch(3) +
                ":" + ch(4) + ":" + ch(5) + " with rgbimage\n";
    }
    std::string body = Common() + "set multiplot layout 2,3 title 'Rendered camera images on the nominal trajectory'\n"
                                  "unset key\nunset grid\nset size ratio -1\nset tics out font ',7'\n"
                                  "set xlabel 'u [px]'\nset ylabel 'v [px]'\n" + top + bottom;
    body += "unset multiplot\n";
    spdlog::info("report: rendered 3 sample images ({}x{}, {} spp) in {:.2f} s", cam.width_px, cam.height_px,
                 ro.samples_per_pixel, rc.Seconds());
    add_figure("fig3_sample_images", "Fig. 3 — sample rendered images",
               "The ray-traced camera image (Embree, textured Earth, sun and shadows, sensor noise) at t0, T/2 and T on the "
               "nominal attitude and relative position (render::Renderer, " +
                   std::to_string(ro.samples_per_pixel) + " samples per pixel, seed seeds.base, the sun, sensor and "
                   "materials of the scenario's [render] section). Bottom row: the same pixels zoomed on the target's projected centre, brightness "
                   "scaled so the brightest pixel there is white (the figure is for the eye; the CNN sees the top row).",
               body, 1200, 820);
  }

  // ---- Fig. 5: the nominal trajectory in the camera frame -----------------------------------
  {
    std::vector<std::vector<double>> track, perr;
    for (const auto& s : nominal.samples) {
      const Vec3 los_B = MrpToDcm(s.sigma_BN) * guidance.LineOfSightN(s.t);
      if (auto uv = cam.Project(los_B)) track.push_back({(*uv)[0], (*uv)[1], s.t});
      perr.push_back({s.t, s.pointing_error_deg});
    }
    if (track.empty()) throw RunError("report: figure fig5_camera_frame: the target is behind the camera on the whole nominal");
    const std::string ftrack = gp.Data("track.dat", track), fperr = gp.Data("perr.dat", perr);
    // The margin box about the principal point (pinhole half-angles; a distorted camera's true
    // border is curved, docs/rendering.md); for the square fov_deg camera it is centred in the image.
    const double W = cam.width_px, H = cam.height_px, cu = cam.Cx(), cv = cam.Cy();
    const double half = scenario.camera.MinHalfFovDeg() - scenario.constraints.fov_margin_deg;
    const double du = cam.Fx() * std::tan(half * M_PI / 180.0), dv = cam.Fy() * std::tan(half * M_PI / 180.0);
    std::string body = Common() + "set multiplot layout 1,2 title 'Nominal trajectory as seen in the camera frame'\n";
    body += "set title 'target image-plane track (colour: t [s])'\nset size ratio -1\n";
    body += "set xrange [-0.05*" + FormatFull(W) + ":1.05*" + FormatFull(W) + "]\nset yrange [1.05*" + FormatFull(H) +
            ":-0.05*" + FormatFull(H) + "]\n";
    body += "set xlabel 'u [px]'\nset ylabel 'v [px]'\nset palette rgb 33,13,10\nset cbrange [" + FormatFull(T0) + ":" +
            FormatFull(T) + "]\nset colorbox\n";
    body += "set object 1 rect from 0,0 to " + FormatFull(W) + "," + FormatFull(H) + " fs empty border lc rgb 'black' lw 1.5\n";
    body += "set object 2 rect from " + FormatFull(cu - du) + "," + FormatFull(cv - dv) + " to " + FormatFull(cu + du) +
            "," + FormatFull(cv + dv) + " fs empty border lc rgb '#c03030' dt 2\n";
    body += "set label 1 'field of view' at " + FormatFull(0.02 * W) + "," + FormatFull(0.04 * H) + " font ',8'\n";
    body += "set label 2 'FOV margin' at " + FormatFull(cu - du + 1) + "," + FormatFull(cv - dv - 1.5) +
            " tc rgb '#c03030' font ',8'\n";
    body += "set label 3 '' at " + FormatFull(cu) + "," + FormatFull(cv) + " point pt 1 ps 2 lc rgb 'black'\n";
    body += "plot " + ftrack + " using 1:2:3 with lines lw 2.5 lc palette title 'target (+: boresight)', " + ftrack +
            " every ::0::0 using 1:2 with points pt 7 ps 1.2 lc rgb 'black' title 'start'\n";
    body += "unset object 1\nunset object 2\nunset label 1\nunset label 2\nunset label 3\nunset colorbox\nset size noratio\n";
    body += "set title 'pointing error (boresight to target)'\nset autoscale\nset xrange [" + FormatFull(T0) + ":" +
            FormatFull(T) + "]\nset xlabel 't [s]'\nset ylabel 'pointing error [deg]'\n";
    body += "plot " + fperr + " using 1:2 with lines lw 2 lc rgb '#4a6fa5' title 'nominal', " + FormatFull(half) +
            " with lines dt 2 lc rgb '#c03030' title 'half FOV - margin'\nunset multiplot\n";
    double max_err = 0;
    for (const auto& p : perr) max_err = std::max(max_err, p[1]);
    add_figure("fig5_camera_frame", "Fig. 5 — nominal trajectory in the camera frame",
               "Left: the target's projection (u, v) in the image over the horizon (pinhole camera on +x_B, " +
                   Fmt("%.0f deg FOV", scenario.camera.fov_deg) + "), the image border and the FOV-margin box of "
                   "constraints.fov_margin_deg. Right: the angle between boresight and target (max " + Fmt("%.2f deg", max_err) +
                   ", final " + Fmt("%.2g deg", perr.back()[1]) + ").",
               body, 1200, 500);
  }

  // ---- Fig. 6: error profile s(t), γ(t), l(t) -----------------------------------------------
  std::string profile_source;
  {
    ErrorProfile fine;
    if (learned) {
      fine = *learned;
      profile_source = "learned (error_model.json)";
    } else {
      fine = SyntheticErrorProfile(scenario, nominal);
      profile_source = "synthetic ([synthetic_error], as the synthesis used)";
    }
    std::vector<std::vector<double>> pf, steps, ustep;
    for (size_t i = 0; i < fine.t.size(); ++i) pf.push_back({fine.t[i], fine.s[i], fine.gamma[i], fine.l[i]});
    auto stair = [&](const Funnel& fu, std::vector<std::vector<double>>* out) {
      for (size_t k = 0; k + 1 < fu.t.size(); ++k) {
        const double g = std::max(0.0, fu.l[k] - fu.r * fu.s[k]);
        out->push_back({fu.t[k], fu.s[k], g, fu.l[k]});
        out->push_back({fu.t[k + 1], fu.s[k], g, fu.l[k]});
      }
    };
    stair(funnel, &steps);
    {
      // The uniform baseline's one s and one l (ErrorProfile::Uniform, as synthesize used them).
      const ErrorProfile u = fine.Uniform();
      ustep.push_back({T0, u.s[0], u.gamma[0], u.l[0]});
      ustep.push_back({T, u.s[0], u.gamma[0], u.l[0]});
    }
    const std::string fpf = gp.Data("profile.dat", pf), fst = gp.Data("steps.dat", steps), fus = gp.Data("usteps.dat", ustep);
    // Per-sample errors of the learned model (error_samples.csv of rcvs errmodel), when present.
    std::vector<std::vector<double>> s1_pts, s2_in, s2_out;
    const fs::path samples_csv = run_dir / "error_samples.csv";
    if (learned && fs::exists(samples_csv)) {
      const CsvTable tab = ParseCsv(ReadFile(samples_csv, "error_samples.csv"), samples_csv.string());
      const int cs = tab.Column("split", "error_samples.csv"), ct = tab.Column("t", "error_samples.csv"),
                ce = tab.Column("eta_norm", "error_samples.csv"), cn = tab.Column("e_norm", "error_samples.csv"),
                cb = tab.Column("bound", "error_samples.csv");
      for (const auto& r : tab.rows) {
        const std::vector<double> row = {r[ct], r[ce], r[cn], r[cb] > 0 ? r[cn] / r[cb] : 0.0};
        if (r[cs] == 1) {
          s1_pts.push_back(row);
        } else {
          (r[cn] <= r[cb] ? s2_in : s2_out).push_back(row);
        }
      }
    }
    const bool scatter = !s1_pts.empty() && !s2_in.empty();
    const bool lipschitz = method == "lipschitz" || !learned;
    std::string body = Common() + "set multiplot layout " + (scatter ? "2" : "1") + ",3 title " +
                       GnuplotQuote("Perception error bound |De| <= s(t)|Dη| + l(t)  (" + Literal(profile_source) + ")") +
                       "\nset xlabel 't [s]'\nset xrange [" + FormatFull(T0) + ":" + FormatFull(T) + "]\n";
    double ymax[3] = {0, 0, 0};
    for (const auto* rows : {&pf, &steps, &ustep})
      for (const auto& r : *rows)
        for (int c = 0; c < 3; ++c) ymax[c] = std::max(ymax[c], r[c + 1]);
    const char* names[3] = {"slope s(t) [-]", "γ(t) [-] (scaled)", "offset l(t) [-] (scaled)"};
    const char* titles[3] = {"s(t)", "γ(t) = |De| on the nominal", "l(t)"};
    for (int c = 0; c < 3; ++c) {
      const std::string col = std::to_string(c + 2);
      body += "set title " + GnuplotQuote(titles[c]) + "\nset ylabel " + GnuplotQuote(names[c]) + "\nset yrange [0:" +
              FormatFull(ymax[c] > 0 ? 1.3 * ymax[c] : 1.0) + "]\n";
      // γ(t) is the error on the nominal; the uniform baseline has no γ of its own (one s, one l).
      body += "plot " + (c == 1 ? std::string() : fus + " using 1:" + col + " with lines lw 3 lc rgb '#e07b00' title 'uniform baseline', ") + fpf +
              " using 1:" + col + " with lines lw 2 lc rgb '#4a6fa5' title 'profile'" +
              (c == 1 ? std::string("\n")
                      : ", " + fst + " using 1:" + col + " with lines lw 1 lc rgb '#1b2f4f' dt 2 title 'per interval (LMIs)'\n");
    }
    if (scatter) {
      const std::string f1 = gp.Data("err_s1.dat", s1_pts), f2 = gp.Data("err_s2.dat", s2_in);
      const std::string f3 = s2_out.empty() ? std::string() : gp.Data("err_s2_out.dat", s2_out);
      auto outliers = [&](const std::string& cols) {
        return f3.empty() ? std::string() : ", " + f3 + " using " + cols + " with points pt 2 ps 0.9 lc rgb '#c03030' title 'S2 not covered'";
      };
      body += "set title 'errors around the nominal (paper Fig. 6)'\nset xlabel '|Dη| [-]'\nset ylabel '|De| [-]'\n"
              "set autoscale x\nset xrange [0:*]\nset autoscale y\nset yrange [0:*]\nset key top left\n";
      body += "plot " + f1 + " using 2:3 with points pt 7 ps 0.25 lc rgb '#9aa5b1' title 'S1 (fit)', " + f2 +
              " using 2:3 with points pt 7 ps 0.35 lc rgb '#4a6fa5' title 'S2 (held out)'" + outliers("2:3") + "\n";
      body += "set title '|De| over time'\nset xlabel 't [s]'\nset xrange [" + FormatFull(T0) + ":" + FormatFull(T) +
              "]\nset ylabel '|De| [-]'\n";
      body += "plot " + f1 + " using 1:3 with points pt 7 ps 0.25 lc rgb '#9aa5b1' title 'S1', " + f2 +
              " using 1:3 with points pt 7 ps 0.35 lc rgb '#4a6fa5' title 'S2'" + outliers("1:3") + ", " + fpf +
              " using 1:($2*" + FormatFull(funnel.r) + "+$4) with lines lw 2 lc rgb '#1b2f4f' title 's(t) r + l(t)'\n";
      body += "set title 'S2 coverage: |De| / (s|Dη| + l) (<= 1 covered)'\nset ylabel 'ratio [-]'\nset yrange [0:*]\n";
      body += "plot " + f2 + " using 1:4 with points pt 7 ps 0.35 lc rgb '#4a6fa5' title 'S2'" + outliers("1:4") +
              ", 1 with lines dt 2 lc rgb '#c03030' title 'bound'\n";
    }
    body += "unset multiplot\n";
    const std::string construction =
        !learned ? "the synthetic profile of [synthetic_error] (gamma = max(0, l - r s))"
        : lipschitz
            ? "the paper's construction (lipschitz, Sect. II.B): s(t) = safety × the largest slope "
              "|e(x) - e(x_d)|/|x - x_d| over the stamp's S1 samples, l(t) = r s(t) + gamma(t)"
            : "the envelope fit (docs/errormodel.md): (s, l) = safety × the tightest affine bound |De| <= s|Dη| + l over "
              "the stamp's S1 samples, tightest at |Dη| = w r";
    add_figure("fig6_error_profile", "Fig. 6 — perception error profile",
               "The error bound of paper Sect. II.B in the scaled norm of the synthesis (r = " + Fmt("%g", funnel.r) +
                   "), from " + construction + ". Source: " + profile_source +
                   ". Dashed: the per-interval maxima the state-dependent funnel's LMIs use (funnel.json nodes[].s, l); "
                   "orange: the uniform baseline (one s, one l for the whole horizon)." +
                   (scatter ? " Bottom: every S1 and S2 sample of the composed map (error_samples.csv): the error against "
                              "the deviation, over time with the bound at |Dη| = r, and the held-out S2 samples' ratio to "
                              "their bound."
                            : ""),
               body, 1200, scatter ? 800 : 430);
  }

  // ---- Fig. 7a: funnel on each state with Monte Carlo trajectories -------------------------
  std::vector<double> tf;  // dense times: the nominal rows
  for (const auto& s : nominal.samples) tf.push_back(s.t);
  auto campaign_files = [&](bool control) {
    std::vector<std::pair<std::string, std::string>> files;  // campaign, file
    for (const auto& [name, runs] : trajectories) {
      std::vector<std::vector<double>> rows;
      for (const auto& r : runs) {
        for (size_t i = 0; i < r.t.size(); ++i) {
          std::vector<double> row = {r.t[i]};
          if (control) {
            for (int a = 0; a < 3; ++a) row.push_back(r.u[i][a]);
          } else {
            const Vec6 x = interp.State(std::clamp(r.t[i], T0, T)) + r.eta[i];
            for (int a = 0; a < 6; ++a) row.push_back(x[a]);
          }
          rows.push_back(row);
        }
        rows.push_back({});
      }
      files.emplace_back(name, gp.Data(std::string(control ? "mcu_" : "mcx_") + name + ".dat", rows));
    }
    return files;
  };
  auto mc_plots = [&](const std::vector<std::pair<std::string, std::string>>& files, int col) {
    std::string s;
    int c = 0;
    for (const auto& [name, file] : files) {
      const auto it = trajectories.find(name);
      s += ", " + file + " using 1:" + std::to_string(col) + " with lines lw 0.6 lc rgb '" + kCampaignColor[std::min(c, 1)] +
           "' title " + GnuplotQuote("Monte Carlo: " + name + " (" + std::to_string(it->second.size()) + " runs)");
      ++c;
    }
    return s;
  };
  {
    std::vector<std::vector<double>> rows;
    for (size_t k = 0; k < tf.size(); ++k) {
      const Vec6 x = nominal.samples[k].AttitudeState();
      const Mat6 Q = funnel.QAt(tf[k]);
      std::vector<double> row = {tf[k]};
      for (int i = 0; i < 6; ++i) row.push_back(x[i]);
      for (int i = 0; i < 6; ++i) row.push_back(x[i] - std::sqrt(Q(i, i)));
      for (int i = 0; i < 6; ++i) row.push_back(x[i] + std::sqrt(Q(i, i)));
      rows.push_back(row);
    }
    const std::string ff = gp.Data("funnel.dat", rows);
    const auto mc = campaign_files(false);
    std::string body = Common() + "set multiplot layout 2,3 title " +
                       GnuplotQuote("Funnel projected on each state: x^{nom}_i(t) ± (Q_{ii}(t))^{1/2}, "
                                    "physical units, with Monte Carlo trajectories") +
                       "\nset xlabel 't [s]'\nset xrange [" + FormatFull(T0) + ":" + FormatFull(T) + "]\n";
    for (int i = 0; i < 6; ++i) {
      const std::string c = std::to_string(i + 2), lo = std::to_string(i + 8), hi = std::to_string(i + 14);
      body += "set title " + GnuplotQuote(kStateName[i]) + " noenhanced\nset ylabel " + GnuplotQuote(kStateLabel[i]) + "\n";
      body += std::string(i == 0 ? "set key top right\n" : "unset key\n");
      body += "plot " + ff + " using 1:" + lo + ":" + hi + " with filledcurves fc rgb '#c6d8ef' fs solid 0.8 title 'funnel E_Q(t)'" +
              mc_plots(mc, i + 2) + ", " + ff + " using 1:" + c + " with lines lw 1.8 lc rgb 'black' title 'nominal'\n";
    }
    body += "unset multiplot\n";
    std::string mc_text = trajectories.empty() ? "no Monte Carlo trajectories (mc_trajectories.csv absent)" : "";
    for (const auto& [name, runs] : trajectories) {
      mc_text += (mc_text.empty() ? "" : "; ") + std::to_string(runs.size()) + " kept runs of the '" + name + "' campaign";
    }
    add_figure("fig7a_funnel_states", "Fig. 7a — funnel projections on each state",
               "Band: the nominal x̄_i(t) ± sqrt(Q_ii(t)) with Q(t) the first-order hold of funnel.json nodes[].Q "
               "(physical: MRP and rad/s; the scaled funnel is D Q D with D = diag(scaling)). Black: the nominal. "
               "Thin lines: closed-loop Monte Carlo trajectories from verify (" + mc_text + ").",
               body, 1200, 720);
  }

  // ---- Fig. 7b: control ellipsoid projections with control histories -----------------------
  double bound_peak = 0.0;
  {
    std::vector<std::vector<double>> rows;
    for (size_t k = 0; k < tf.size(); ++k) {
      const Vec3 u = nominal.samples[k].u_B;
      const Mat6 Q = funnel.QAt(tf[k]);
      const MatX Y = funnel.YAt(tf[k]);
      const Mat3 KQK = Y * Q.ldlt().solve(Y.transpose());  // K Q Kᵀ = Y Q⁻¹ Yᵀ
      const Mat3 R = funnel.RAt(tf[k]);
      std::vector<double> row = {tf[k]};
      for (int i = 0; i < 3; ++i) row.push_back(u[i]);
      for (int i = 0; i < 3; ++i) row.push_back(u[i] - std::sqrt(std::max(KQK(i, i), 0.0)));
      for (int i = 0; i < 3; ++i) row.push_back(u[i] + std::sqrt(std::max(KQK(i, i), 0.0)));
      for (int i = 0; i < 3; ++i) row.push_back(u[i] - std::sqrt(R(i, i)));
      for (int i = 0; i < 3; ++i) row.push_back(u[i] + std::sqrt(R(i, i)));
      for (int i = 0; i < 3; ++i) bound_peak = std::max(bound_peak, std::abs(u[i]) + std::sqrt(std::max(KQK(i, i), 0.0)));
      rows.push_back(row);
    }
    const std::string ff = gp.Data("control.dat", rows);
    const auto mc = campaign_files(true);
    std::string body = Common() + "set multiplot layout 1,3 title " +
                       GnuplotQuote("Control ellipsoid projections: u^{nom}_i(t) ± ((KQK^T)_{ii})^{1/2} "
                                    "and the R_{max} bound, with Monte Carlo control histories") +
                       "\nset xlabel 't [s]'\nset xrange [" + FormatFull(T0) + ":" + FormatFull(T) + "]\nset yrange [" +
                       FormatFull(-1.2 * u_max) + ":" + FormatFull(1.75 * u_max) + "]\n";
    for (int i = 0; i < 3; ++i) {
      const std::string c = std::to_string(i + 2), lo = std::to_string(i + 5), hi = std::to_string(i + 8),
                        rlo = std::to_string(i + 11), rhi = std::to_string(i + 14);
      body += "set title 'u_B_" + std::to_string(i + 1) + "' noenhanced\nset ylabel 'torque [N m]'\n";
      body += std::string(i == 0 ? "set key top left horizontal maxrows 3 width -2\n" : "unset key\n");
      body += "plot " + ff + " using 1:" + lo + ":" + hi + " with filledcurves fc rgb '#c6d8ef' fs solid 0.8 title 'K E_Q(t)', " +
              FormatFull(u_max) + " with lines dt 3 lw 1.5 lc rgb '#c03030' title 'torque limit', " + FormatFull(-u_max) +
              " with lines dt 3 lw 1.5 lc rgb '#c03030' notitle, " +
              ff + " using 1:" + rlo + " with lines dt 2 lw 1.5 lc rgb '#1b2f4f' title 'E_{R_{max}}(t)', " + ff +
              " using 1:" + rhi + " with lines dt 2 lw 1.5 lc rgb '#1b2f4f' notitle" + mc_plots(mc, i + 2) + ", " + ff +
              " using 1:" + c + " with lines lw 1.8 lc rgb 'black' title 'nominal'\n";
    }
    body += "unset multiplot\n";
    add_figure("fig7b_control", "Fig. 7b — control ellipsoid projections",
               "Band: ū_i(t) ± sqrt((K Q Kᵀ)_ii(t)) = ± sqrt((Y Q⁻¹ Yᵀ)_ii) with first-order-hold Q, Y (the "
               "certified feedback range, physical N·m); dashed: ū_i ± sqrt(R_max,ii) (Eq. 38, the torque-box "
               "ellipsoid; torque limit ±" + Fmt("%g N m", u_max) + "; R_max is known at the nodes and drawn first-order "
                   "hold around the fine nominal, so between nodes it can poke past the limit). Thin lines: Monte Carlo "
                   "torque commands.",
               body, 1200, 450);
  }

  // ---- Fig. 8: γ-iteration history ------------------------------------------------------------
  {
    // Every Q-problem of the γ-iteration in order; a record with iteration 0 starts an attempt
    // (the μ search restarts Algorithm 1 with another μ; its note says which).
    std::vector<std::vector<double>> rows, failed;
    std::string labels;
    int attempts = 0;
    for (size_t i = 0; i < funnel.kappa_history.size(); ++i) {
      const json& h = funnel.kappa_history[i];
      const std::string w = "funnel.json.kappa_history[" + std::to_string(i) + "]";
      const double x = static_cast<double>(i + 1);
      const int it = static_cast<int>(Num(h, "iteration", w));
      rows.push_back({x, Num(h, "kappa", w), Num(h, "kappa_original", w), Num(h, "gamma_max", w), static_cast<double>(it)});
      const std::string status = h.value("status", "");
      if (status != "kSolved" && status != "kSolvedInaccurate") failed.push_back({x, 0.0});
      if (it == 0) {
        ++attempts;
        const std::string note = h.value("note", "");
        const std::string mu = note.rfind("mu = ", 0) == 0 ? note.substr(5) : "";
        labels += "set arrow from " + FormatFull(x - 0.5) + ", graph 0 to " + FormatFull(x - 0.5) +
                  ", graph 1 nohead dt 3 lc rgb '#888888'\n";
        if (!mu.empty()) {
          labels += "set label " + GnuplotQuote("μ = " + Fmt("%g", std::atof(mu.c_str()))) + " at " +
                    FormatFull(x - 0.4) + ", graph 0.95 font ',8' tc rgb '#555555'\n";
        }
      }
    }
    if (rows.empty()) throw InputError("funnel.json.kappa_history: empty (the gamma-iteration recorded no iteration)");
    const std::string fh = gp.Data("history.dat", rows);
    const std::string ffail = failed.empty() ? "" : gp.Data("history_failed.dat", failed);
    const double kappa_tol = scenario.synthesis.kappa_tol;
    std::string body = Common() + "set multiplot layout 1,2 title " +
                       GnuplotQuote(std::string("γ-iteration (Algorithm 1): ") +
                                    (funnel.converged ? "converged" : "NOT converged") + "; " +
                                    std::to_string(rows.size()) + " Q-problems in " + std::to_string(attempts) +
                                    " attempt(s) (x: Algorithm 1 iteration within the attempt)") +
                       "\nset xlabel 'iteration'\nset xrange [0.5:" + FormatFull(rows.size() + 0.5) + "]\n" + labels;
    body += "set title 'fill ratio κ'\nset ylabel 'κ [-]'\nset yrange [0:1.15]\nset key bottom right\n";
    body += "plot " + fh + " using 1:2:xtic(5) with linespoints pt 7 lw 2 lc rgb '#4a6fa5' title 'κ vs contracted bound', " + fh +
            " using 1:3 with linespoints pt 5 lw 2 lc rgb '#e07b00' title 'κ vs original Q_{max}', " +
            FormatFull(kappa_tol) + " with lines dt 2 lc rgb '#c03030' title 'κ_{tol}'" +
            (ffail.empty() ? "" : ", " + ffail + " using 1:2 with points pt 2 ps 2 lw 2 lc rgb '#c03030' title 'Q-problem infeasible'") +
            "\n";
    body += "set title 'largest γ over the intervals'\nset ylabel 'γ_{max} [-] (scaled)'\nset yrange [0:*]\n"
            "set key top right\n";
    body += "plot " + fh + " using 1:4:xtic(5) with linespoints pt 7 lw 2 lc rgb '#1b2f4f' title 'γ_{max} (M-problem)'\n"
            "unset multiplot\n";
    add_figure("fig8_gamma_iteration", "Fig. 8 — γ-iteration history",
               "Every Q-problem of Algorithm 1 in order (funnel.json kappa_history; dotted lines separate the attempts of "
               "the μ search): the fill ratio kappa = min_i sqrt(Q_ii/Qbound_ii) against the contracted bound (the "
               "convergence test, tolerance synthesis.kappa_tol = " + Fmt("%g", kappa_tol) +
                   ") and against the original Q_max of paper Eq. 38 (docs/theory.md item 4), and the largest "
                   "M-problem gamma. Red crosses: Q-problems that did not solve (their kappa is recorded as 0).",
               body, 1200, 430);
  }

  // ---- State-dependent vs uniform funnels ---------------------------------------------------------
  // The uniform baseline may be infeasible (funnel_uniform.json converged = false, no nodes): the
  // state-dependent model then certifies where one s, one l for the whole horizon does not.
  const bool uniform_ok = uniform.converged && uniform.HasNodes();
  const double volume_ratio = uniform_ok ? funnel.EntryVolume() / uniform.EntryVolume() : NAN;
  const std::string ratio_text = uniform_ok ? Fmt("%.4f", volume_ratio)
                                 : uniform.HasNodes() ? Fmt("%.4f", funnel.EntryVolume() / uniform.EntryVolume()) +
                                                            " (baseline not converged)"
                                                      : std::string("uniform baseline infeasible");
  {
    std::vector<std::vector<double>> rows;
    for (double t : tf) {
      const Mat6 Q = funnel.QAt(t);
      const Mat6 U = uniform.HasNodes() ? uniform.QAt(t) : Mat6::Zero();
      std::vector<double> row = {t};
      for (int i = 0; i < 6; ++i) row.push_back(std::sqrt(Q(i, i)));
      for (int i = 0; i < 6; ++i) row.push_back(std::sqrt(U(i, i)));
      for (int i = 0; i < 6; ++i) row.push_back(-std::sqrt(Q(i, i)));
      for (int i = 0; i < 6; ++i) row.push_back(-std::sqrt(U(i, i)));
      rows.push_back(row);
    }
    const std::string ff = gp.Data("compare.dat", rows);
    std::string body = Common() + "set multiplot layout 2,3 title " +
                       GnuplotQuote("State-dependent vs uniform error model: funnel half-widths ±(Q_{ii}(t))^{1/2} "
                                    "(entry volume ratio: " + ratio_text + ")") +
                       "\nset xlabel 't [s]'\nset xrange [" + FormatFull(T0) + ":" + FormatFull(T) + "]\n";
    for (int i = 0; i < 6; ++i) {
      const std::string a = std::to_string(i + 2), b = std::to_string(i + 8), na = std::to_string(i + 14),
                        nb = std::to_string(i + 20);
      body += "set title " + GnuplotQuote(std::string("deviation of ") + kStateName[i]) + " noenhanced\nset ylabel " +
              GnuplotQuote(std::string("δ") + kStateLabel[i]) + "\n";
      body += std::string(i == 0 ? "set key bottom right opaque\n" : "unset key\n");
      body += "plot " + ff + " using 1:" + na + ":" + a + " with filledcurves fc rgb '#c6d8ef' fs solid 0.8 title 'state-dependent'" +
              (uniform.HasNodes() ? ", " + ff + " using 1:" + b + " with lines lw 2 lc rgb '#e07b00' title 'uniform', " + ff +
                                        " using 1:" + nb + " with lines lw 2 lc rgb '#e07b00' notitle\n"
                                  : std::string("\n"));
    }
    body += "unset multiplot\n";
    add_figure("fig_funnel_vs_uniform", "State-dependent vs uniform funnel",
               "The funnel's half-width sqrt(Q_ii(t)) around the nominal for the state-dependent error model (funnel.json, "
               "band) and the uniform baseline with one s and one l for the whole horizon (funnel_uniform.json, lines). " +
                   (uniform.HasNodes()
                        ? "Entry volume ratio (det Q_sd(t0) / det Q_uniform(t0))^(1/6) = " + ratio_text + "."
                        : std::string("The uniform baseline is infeasible: no funnel exists with its one s and one l "
                                      "(funnel_uniform.json: converged = false, its message names the binding constraint "
                                      "families), so only the state-dependent funnel is drawn.")),
               body, 1200, 720);
  }
  // ---- Fig. 9: pointing error vs time, the certified law and the uncertified baseline -------------
  {
    // The boresight–target angle of the true attitude σ̄(t) + δσ of every kept run; the log scale
    // needs a floor (the nominal reaches ~1e-14 deg).
    const double floor_deg = 1e-3;
    auto angle = [&](double t, const Vec3& sigma) { return std::max(floor_deg, guidance.PointingErrorDeg(sigma, t)); };
    std::vector<std::vector<double>> nom;
    for (const auto& smp : nominal.samples) nom.push_back({smp.t, angle(smp.t, smp.AttitudeState().head<3>())});
    std::string plots = "plot " + gp.Data("pointing_nominal.dat", nom) +
                        " using 1:2 with lines lw 2.5 lc rgb '#222222' title 'nominal (exact state)'";
    struct Style {
      const char* campaign;
      const char* color;
      const char* title;
    };
    const Style styles[] = {{"model", "#bbbbbb", "certified law, model errors at the bound"},
                            {"vision_baseline", "#e07b00", "uncertified tracking law on the CNN estimate"},
                            {"vision", "#4a6fa5", "certified law, CNN in the loop"}};
    std::string shown;
    for (const auto& st : styles) {
      const auto it = trajectories.find(st.campaign);
      if (it == trajectories.end()) continue;
      std::vector<std::vector<double>> rows;
      for (const McRun& r : it->second) {
        for (size_t i = 0; i < r.t.size(); ++i) {
          const double t = std::clamp(r.t[i], T0, T);
          rows.push_back({r.t[i], angle(t, Vec3(interp.State(t).head<3>() + r.eta[i].head<3>()))});
        }
        rows.push_back({});
      }
      plots += ", " + gp.Data(std::string("pointing_") + st.campaign + ".dat", rows) + " using 1:2 with lines lw 0.8 lc rgb '" +
               st.color + "' title " + GnuplotQuote(std::string(st.title) + " (" + std::to_string(it->second.size()) + " runs)");
      shown += std::string(shown.empty() ? "" : ", ") + st.campaign;
    }
    std::string bound_text = "verify.json has no certified terminal pointing bound";
    if (verify.contains("terminal_pointing")) {
      const double b = Num(verify["terminal_pointing"], "certified_bound_deg", "verify.json.terminal_pointing");
      plots += ", " + gp.Data("pointing_bound.dat", {{T, b}}) +
               " using 1:2 with points pt 9 ps 2 lc rgb '#c03030' title " +
               GnuplotQuote("certified terminal bound over E_Q(t_f): " + Fmt("%.2f deg", b));
      bound_text = "the triangle at t_f is the certified terminal pointing bound (verify.json terminal_pointing), the "
                   "largest boresight–target angle over E_Q(t_f)";
    }
    const std::string body = Common() + "set title " + GnuplotQuote("Pointing error: angle between the boresight and the target") +
                             "\nset xlabel 't [s]'\nset ylabel 'pointing error [deg]'\nset logscale y\nset yrange [" +
                             FormatFull(floor_deg) + ":*]\nset xrange [" + FormatFull(T0) + ":" + FormatFull(T) +
                             "]\nset key top right\n" + plots + "\n";
    add_figure("fig9_pointing_error", "Fig. 9 — pointing error vs time, certified and uncertified law",
               "The boresight–target angle of the true attitude along the kept runs of mc_trajectories.csv (" +
                   (shown.empty() ? std::string("none: mc_trajectories.csv absent or empty") : shown) +
                   "): the certified law u = u_nom + K(t) y with the CNN + gyro estimate in the loop (blue), the "
                   "uncertified nominal tracking law on the same estimate, same starts and noise (orange, "
                   "verify.vision_baseline), and the certified law with model errors on the error bound (grey); the "
                   "black line is the nominal with the exact state; " + bound_text +
                   ". Values below " + Fmt("%g", floor_deg) + " deg are drawn at that floor.",
               body, 1200, 640);
  }
  progress.Finish();

  // ---- headline numbers -----------------------------------------------------------------------
  auto& H = page.headline;
  const json& last = funnel.kappa_history.back();
  H.push_back({"funnel converged", funnel.converged ? "yes" : "no", "funnel.json converged"});
  H.push_back({"synthesis message", funnel.message, "funnel.json message"});
  H.push_back({"γ-iterations", std::to_string(funnel.kappa_history.size()), "funnel.json kappa_history"});
  H.push_back({"κ (vs contracted bound / vs original Q_max)",
               Fmt("%.4f", Num(last, "kappa", "kappa_history")) + " / " + Fmt("%.4f", Num(last, "kappa_original", "kappa_history")),
               "funnel.json kappa_history[-1]"});
  H.push_back({"μ, λ_V, k̄", Fmt("%g", funnel.mu) + ", " + Fmt("%g 1/s", funnel.lambda_V) + ", " + Fmt("%g", funnel.k_bar),
               "funnel.json mu, lambda_V, k_bar"});
  H.push_back({"error model", funnel.error_model + (learned ? " (error_model.json present)" : " (no error_model.json)"),
               "funnel.json error_model"});
  H.push_back({"certified", certified ? "yes" : "NO", "verify.json certified"});
  if (verify.contains("dense_check") && verify["dense_check"].contains("conditions")) {
    const json& dc = verify["dense_check"];
    double worst = INFINITY;
    std::string worst_name;
    for (const auto& c : dc["conditions"]) {
      const double w = Num(c, "worst", "verify.json.dense_check.conditions[]");
      if (w < worst) {
        worst = w;
        worst_name = c.value("name", "?");
      }
    }
    H.push_back({"dense certificate check",
                 std::string(Bool(dc, "holds", "verify.json.dense_check") ? "holds" : "VIOLATED") + " on " +
                     std::to_string(dc.value("points", 0)) + " points; smallest margin " + Fmt("%.3g", worst) + " (" +
                     worst_name + ")",
                 "verify.json dense_check"});
  }
  if (verify.contains("gamma_check")) {
    const json& g = verify["gamma_check"];
    H.push_back({"γ re-check (dense samples)",
                 std::string(Bool(g, "holds", "verify.json.gamma_check") ? "holds" : "VIOLATED") + ", min relative margin " +
                     Fmt("%.3f", Num(g, "min_relative_margin", "verify.json.gamma_check")) + ", max ‖K̃‖ " +
                     Fmt("%.3f", Num(g, "max_gain_scaled", "verify.json.gamma_check")) + " ≤ k̄",
                 "verify.json gamma_check"});
  }
  double mc_peak = 0.0;
  for (const auto& [name, c] : mc_all.items()) {
    const std::string w = "verify.json.monte_carlo." + name;
    H.push_back({"Monte Carlo '" + name + "': runs in the funnel",
                 Pct(Num(c, "fraction_in_funnel", w)) + " of " + std::to_string(static_cast<int>(Num(c, "runs", w))) +
                     " (control in E_Rmax: " + Pct(Num(c, "fraction_control_in_Rmax", w)) + ", worst max V " +
                     Fmt("%.4f", Num(c, "worst_max_V", w)) + ")",
                 w});
    if (c.contains("terminal_pointing_error_deg")) {
      const json& te = c["terminal_pointing_error_deg"];
      H.push_back({"Monte Carlo '" + name + "': terminal pointing error",
                   "median " + Fmt("%.4f deg", Num(te, "median", w)) + ", p95 " + Fmt("%.4f deg", Num(te, "p95", w)) +
                       ", max " + Fmt("%.4f deg", Num(te, "max", w)),
                   w + ".terminal_pointing_error_deg"});
    }
    if (c.contains("perception_error")) {  // the vision campaign: the CNN's errors along the runs
      const std::string wp = w + ".perception_error";
      const json& pe = c["perception_error"];
      const json& ad = Field(pe, "attitude_error_deg", wp);
      H.push_back({"Monte Carlo '" + name + "': perception error along the runs",
                   "attitude median " + Fmt("%.3f deg", Num(ad, "median", wp)) + ", p95 " +
                       Fmt("%.3f deg", Num(ad, "p95", wp)) + ", max " + Fmt("%.3f deg", Num(ad, "max", wp)) + "; " +
                       Pct(Num(pe, "fraction_within_bound", wp)) + " of " +
                       std::to_string(static_cast<int>(Num(pe, "measurements", wp))) +
                       " measurements within the error model (worst " + Fmt("%.2f", Num(pe, "max_error_over_bound", wp)) +
                       "× the bound)",
                   wp});
      if (pe.contains("channels")) {  // each channel against its own bound s_c|Dη| + l_c
        std::string text;
        for (const auto& [ch, v] : pe["channels"].items()) {
          const std::string wc = wp + ".channels." + ch;
          text += (text.empty() ? "" : "; ") + ch + " " + Pct(Num(v, "fraction_within_bound", wc)) + " (worst " +
                  Fmt("%.2f", Num(v, "max_error_over_bound", wc)) + "×)";
        }
        H.push_back({"Monte Carlo '" + name + "': perception error per channel, within its own bound", text,
                     wp + ".channels"});
      }
    }
    // The peak torque of the certified law: the uncertified baseline is listed, not counted.
    if (c.value("certified_law", true)) mc_peak = std::max(mc_peak, Num(c, "max_torque_Nm", w));
    H.push_back({"Monte Carlo '" + name + "': wall time", Fmt("%.2f s", Num(c, "wall_time_s", w)), w + ".wall_time_s"});
  }
  if (verify.contains("terminal_pointing")) {
    const json& tp = verify["terminal_pointing"];
    H.push_back({"certified terminal pointing bound over E_Q(tf)",
                 Fmt("%.4f deg", Num(tp, "certified_bound_deg", "verify.json.terminal_pointing")) + " (first order " +
                     Fmt("%.4f deg", Num(tp, "first_order_deg", "verify.json.terminal_pointing")) + ")",
                 "verify.json.terminal_pointing"});
  }
  H.push_back({"entry volume ratio vs uniform baseline", ratio_text,
               "(det Q(t0))^(1/6), funnel.json / funnel_uniform.json"});
  double nominal_peak = 0.0;
  for (const auto& s : nominal.samples) nominal_peak = std::max(nominal_peak, s.u_B.cwiseAbs().maxCoeff());
  H.push_back({"peak torque: nominal / funnel bound / Monte Carlo (limit)",
               Fmt("%.3f", nominal_peak) + " / " + Fmt("%.3f", bound_peak) + " / " + Fmt("%.3f", mc_peak) + " N m (" +
                   Fmt("%g N m", u_max) + ")",
               "nominal.csv; max |ū_i| + sqrt((KQKᵀ)_ii); verify.json max_torque_Nm"});
  // An infeasible uniform baseline records no solver (docs/funnel.md): say so, not "?".
  auto solver_time = [](const Funnel& f) {
    return f.solver.is_object() && f.solver.contains("total_seconds") && f.solver["total_seconds"].is_number()
               ? Fmt("%.1f s", f.solver["total_seconds"].get<double>())
               : std::string("infeasible");
  };
  H.push_back({"synthesis time (state-dependent / uniform)", solver_time(funnel) + " / " + solver_time(uniform),
               "funnel*.json solver.total_seconds"});
  if (verify.contains("gamma_check") && verify["gamma_check"].contains("seconds")) {
    H.push_back({"verify: γ re-check time", Fmt("%.2f s", Num(verify["gamma_check"], "seconds", "verify.json.gamma_check")),
                 "verify.json gamma_check.seconds"});
  }
  H.push_back({"controller export", std::string(gains.value("format", "?")) + ", " +
                                        std::to_string(gains.contains("nodes") ? gains["nodes"].size() : 0) + " nodes",
               "gains.json"});
  H.push_back({"report: figures and renders", Fmt("%.1f s", clock.Seconds()), "this stage, before writing the page"});

  page.title = "RCVS report — certified funnel for vision-based attitude tracking";
  page.subtitle = "Run directory " + run_dir.string() + ". Horizon " + Fmt("%g s", T - T0) + ", " +
                  std::to_string(funnel.t.size()) + " funnel nodes, camera " + Fmt("%g deg", scenario.camera.fov_deg) + " / " +
                  std::to_string(cam.width_px) + "x" + std::to_string(cam.height_px) + " px. Certificate: " +
                  (certified ? "verified." : "NOT verified.");
  result.notes = page.notes;
  result.html = out_dir / "report.html";
  WriteFileAtomic(result.html, internal::BuildHtml(page));
  result.seconds = clock.Seconds();
  spdlog::info("report: wrote {} ({} figures) in {:.2f} s", result.html.string(), result.figures.size(), result.seconds);
  return result;
}

}  // namespace rcvs::report
