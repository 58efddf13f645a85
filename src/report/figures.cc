#include "report/internal/figures.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <utility>

#include <Eigen/Dense>
#include <spdlog/spdlog.h>

#include "core/error.h"
#include "core/io.h"
#include "core/log.h"
#include "dynamics/mrp.h"
#include "errormodel/error_profile.h"
#include "render/renderer.h"
#include "report/internal/format.h"
#include "core/interp.h"

namespace rcvs::report::internal {

FigureContext::FigureContext(const Scenario& scenario_in, const ReportInputs& inputs, const ReportOptions& options_in,
                             GnuplotSession& session)
    : scenario(scenario_in),
      options(options_in),
      gp(session),
      T0(inputs.nominal.samples.front().t),
      T(inputs.nominal.samples.back().t),
      interp(inputs.nominal, scenario_in.ego.inertia_kg_m2),
      cam(camera::PinholeCamera::FromConfig(scenario_in.camera)),
      guidance(scenario_in) {}

namespace {

/// Text for a gnuplot enhanced-mode string: '_', '^', '{', '}', '@', '&', '~' printed literally.
std::string Literal(const std::string& t) {
  std::string out;
  for (char c : t) {
    if (c == '_' || c == '^' || c == '{' || c == '}' || c == '@' || c == '&' || c == '~') out += '\\';
    out += c;
  }
  return out;
}

const char* kStateLabel[6] = {"σ_1 [-]", "σ_2 [-]", "σ_3 [-]",
                              "ω_1 [rad/s]", "ω_2 [rad/s]", "ω_3 [rad/s]"};
const char* kStateName[6] = {"sigma_BN_1", "sigma_BN_2", "sigma_BN_3", "omega_BN_B_1", "omega_BN_B_2", "omega_BN_B_3"};
const char* kCampaignColor[2] = {"#4a6fa5", "#e07b00"};  // model, vision (or any second set)

std::string Common() {
  return "set encoding utf8\nset grid lc rgb '#dddddd'\nset border lc rgb '#444444'\nset key top right font ',8' samplen 2\n"
         "set format y '%g'\n";
}

/// The start of a multiplot over the horizon: the common settings, the layout ("rows,cols"), the
/// title, and the time axis [T0, T].
std::string TimeMultiplot(const FigureContext& ctx, const std::string& layout, const std::string& title) {
  return Common() + "set multiplot layout " + layout + " title " + GnuplotQuote(title) +
         "\nset xlabel 't [s]'\nset xrange [" + FormatFull(ctx.T0) + ":" + FormatFull(ctx.T) + "]\n";
}

/// The nominal rows' times [s]: where the bands of Figs. 7a, 7b and the funnel comparison are drawn.
std::vector<double> NominalTimes(const guidance::NominalTrajectory& nominal) {
  std::vector<double> tf;
  for (const auto& s : nominal.samples) tf.push_back(s.t);
  return tf;
}

/// Appends the columns of a band around `centre`: every centre_i - half_i, then every centre_i + half_i.
void AppendBand(const Eigen::VectorXd& centre, const Eigen::VectorXd& half, std::vector<double>* row) {
  for (Eigen::Index i = 0; i < centre.size(); ++i) row->push_back(centre[i] - half[i]);
  for (Eigen::Index i = 0; i < centre.size(); ++i) row->push_back(centre[i] + half[i]);
}

using CampaignFiles = std::vector<std::pair<std::string, std::string>>;  ///< campaign, gnuplot data file

/// One data file per Monte Carlo campaign of mc_trajectories.csv, a blank line after each run: t
/// and the state x̄(t) + η(t), or with `control` t and the torque command.
CampaignFiles WriteCampaignData(const ReportInputs& in, const FigureContext& ctx, bool control) {
  CampaignFiles files;
  for (const auto& [name, runs] : in.trajectories) {
    std::vector<std::vector<double>> rows;
    for (const auto& r : runs) {
      for (size_t i = 0; i < r.t.size(); ++i) {
        std::vector<double> row = {r.t[i]};
        if (control) {
          for (int a = 0; a < 3; ++a) row.push_back(r.u[i][a]);
        } else {
          const Vec6 x = ctx.interp.State(std::clamp(r.t[i], ctx.T0, ctx.T)) + r.eta[i];
          for (int a = 0; a < 6; ++a) row.push_back(x[a]);
        }
        rows.push_back(row);
      }
      rows.push_back({});
    }
    files.emplace_back(name, ctx.gp.Data(std::string(control ? "mcu_" : "mcx_") + name + ".dat", rows));
  }
  return files;
}

/// The gnuplot plot clauses (each starting ", ") of column `col` of every campaign's file.
std::string CampaignPlots(const ReportInputs& in, const CampaignFiles& files, int col) {
  std::string s;
  int c = 0;
  for (const auto& [name, file] : files) {
    const auto it = in.trajectories.find(name);
    s += ", " + file + " using 1:" + std::to_string(col) + " with lines lw 0.6 lc rgb '" + kCampaignColor[std::min(c, 1)] +
         "' title " + GnuplotQuote("Monte Carlo: " + name + " (" + std::to_string(it->second.size()) + " runs)");
    ++c;
  }
  return s;
}

/// Fig. 3: sample rendered images at t0, T/2, T.
FigureDraw SampleImages(const ReportInputs& in, const FigureContext& ctx) {
  Stopwatch rc;
  render::RenderOptions ro = render::RenderOptions::FromScenario(ctx.scenario, ctx.options.threads);
  if (ctx.options.render_spp != 0) ro.samples_per_pixel = ctx.options.render_spp;
  const render::Renderer renderer(ctx.scenario, ro);
  std::string top, bottom;
  const std::string axes = "set xrange [-0.5:" + std::to_string(ctx.cam.width_px) + "-0.5]\nset yrange [" +
                           std::to_string(ctx.cam.height_px) + "-0.5:-0.5]\n";
  const double times[3] = {ctx.T0, 0.5 * (ctx.T0 + ctx.T), ctx.T};
  for (int i = 0; i < 3; ++i) {
    const double t = times[i];
    size_t k = 0;
    while (k + 2 < in.nominal.samples.size() && in.nominal.samples[k + 1].t < t) ++k;
    const auto& a = in.nominal.samples[k];
    const auto& b = in.nominal.samples[k + 1];
    const double w = std::clamp((t - a.t) / (b.t - a.t), 0.0, 1.0);
    render::RenderPose pose;
    pose.t = t;
    pose.sigma_BN = ctx.interp.State(t).head<3>();
    pose.r_BT_H = FirstOrderHold(a.r_BT_H, b.r_BT_H, w);
    const render::Image img = renderer.Render(pose);
    std::string text;
    text.reserve(static_cast<size_t>(img.width) * img.height * 20);
    for (int v = 0; v < img.height; ++v) {
      for (int u = 0; u < img.width; ++u) {
        text += std::to_string(u) + " " + std::to_string(v) + " " + std::to_string(img.at(u, v, 0)) + " " +
                std::to_string(img.at(u, v, 1)) + " " + std::to_string(img.at(u, v, 2)) + "\n";
      }
    }
    const std::string file = ctx.gp.DataText("image" + std::to_string(i) + ".dat", text);
    top += "set title " + GnuplotQuote(Fmt("t = %.1f s", t) + Fmt(", range %.1f m", pose.r_BT_H.norm()) +
                                       Fmt(", mean %.2f DN", img.MeanGray())) +
           "\n" + axes + "plot " + file + " using 1:2:3:4:5 with rgbimage\n";
    // Zoom on the target (its projected centre), brightness stretched so its brightest pixel is 255.
    const auto uv = ctx.cam.Project(dynamics::MrpToDcm(pose.sigma_BN) * ctx.guidance.LineOfSightN(t));
    const double half = std::max(8.0, std::round(0.125 * ctx.cam.width_px));
    const double cu = uv ? std::clamp((*uv)[0], half, ctx.cam.width_px - half) : 0.5 * ctx.cam.width_px;
    const double cv = uv ? std::clamp((*uv)[1], half, ctx.cam.height_px - half) : 0.5 * ctx.cam.height_px;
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
    bottom += "set title " + GnuplotQuote(Fmt("target, zoom %.0fx", 0.5 * ctx.cam.width_px / half) + Fmt(", brightness x%.1f", gain)) +
              "\nset xrange [" + FormatFull(cu - half - 0.5) + ":" + FormatFull(cu + half - 0.5) + "]\nset yrange [" +
              FormatFull(cv + half - 0.5) + ":" + FormatFull(cv - half - 0.5) + "]\nplot " + file + " using 1:2:" + ch(3) +
              ":" + ch(4) + ":" + ch(5) + " with rgbimage\n";
  }
  std::string body = Common() + "set multiplot layout 2,3 title 'Rendered camera images on the nominal trajectory'\n"
                                "unset key\nunset grid\nset size ratio -1\nset tics out font ',7'\n"
                                "set xlabel 'u [px]'\nset ylabel 'v [px]'\n" + top + bottom;
  body += "unset multiplot\n";
  spdlog::info("report: rendered 3 sample images ({}x{}, {} spp) in {:.2f} s", ctx.cam.width_px, ctx.cam.height_px,
               ro.samples_per_pixel, rc.Seconds());
  return {"The ray-traced camera image (Embree, textured Earth, sun and shadows, sensor noise) at t0, T/2 and T on the "
          "nominal attitude and relative position (render::Renderer, " +
              std::to_string(ro.samples_per_pixel) + " samples per pixel, seed seeds.base, the sun, sensor and "
              "materials of the scenario's [render] section). Bottom row: the same pixels zoomed on the target's projected centre, brightness "
              "scaled so the brightest pixel there is white (the figure is for the eye; the CNN sees the top row).",
          body, 1200, 820};
}

/// Fig. 5: the nominal trajectory in the camera frame.
FigureDraw CameraFrame(const ReportInputs& in, const FigureContext& ctx) {
  std::vector<std::vector<double>> track, perr;
  for (const auto& s : in.nominal.samples) {
    const Vec3 los_B = dynamics::MrpToDcm(s.sigma_BN) * ctx.guidance.LineOfSightN(s.t);
    if (auto uv = ctx.cam.Project(los_B)) track.push_back({(*uv)[0], (*uv)[1], s.t});
    perr.push_back({s.t, s.pointing_error_deg});
  }
  if (track.empty()) throw RunError("report: figure fig5_camera_frame: the target is behind the camera on the whole nominal");
  const std::string ftrack = ctx.gp.Data("track.dat", track), fperr = ctx.gp.Data("perr.dat", perr);
  // The margin box about the principal point (pinhole half-angles; a distorted camera's true
  // border is curved, docs/rendering.md); for the square fov_deg camera it is centred in the image.
  const double W = ctx.cam.width_px, H = ctx.cam.height_px, cu = ctx.cam.Cx(), cv = ctx.cam.Cy();
  const double half = ctx.scenario.camera.MinHalfFovDeg() - ctx.scenario.constraints.fov_margin_deg;
  const double du = ctx.cam.Fx() * std::tan(half * M_PI / 180.0), dv = ctx.cam.Fy() * std::tan(half * M_PI / 180.0);
  std::string body = Common() + "set multiplot layout 1,2 title 'Nominal trajectory as seen in the camera frame'\n";
  body += "set title 'target image-plane track (colour: t [s])'\nset size ratio -1\n";
  body += "set xrange [-0.05*" + FormatFull(W) + ":1.05*" + FormatFull(W) + "]\nset yrange [1.05*" + FormatFull(H) +
          ":-0.05*" + FormatFull(H) + "]\n";
  body += "set xlabel 'u [px]'\nset ylabel 'v [px]'\nset palette rgb 33,13,10\nset cbrange [" + FormatFull(ctx.T0) + ":" +
          FormatFull(ctx.T) + "]\nset colorbox\n";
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
  body += "set title 'pointing error (boresight to target)'\nset autoscale\nset xrange [" + FormatFull(ctx.T0) + ":" +
          FormatFull(ctx.T) + "]\nset xlabel 't [s]'\nset ylabel 'pointing error [deg]'\n";
  body += "plot " + fperr + " using 1:2 with lines lw 2 lc rgb '#4a6fa5' title 'nominal', " + FormatFull(half) +
          " with lines dt 2 lc rgb '#c03030' title 'half FOV - margin'\nunset multiplot\n";
  double max_err = 0;
  for (const auto& p : perr) max_err = std::max(max_err, p[1]);
  return {"Left: the target's projection (u, v) in the image over the horizon (pinhole camera on +x_B, " +
              Fmt("%.0f deg FOV", ctx.scenario.camera.fov_deg) + "), the image border and the FOV-margin box of "
              "constraints.fov_margin_deg. Right: the angle between boresight and target (max " + Fmt("%.2f deg", max_err) +
              ", final " + Fmt("%.2g deg", perr.back()[1]) + ").",
          body, 1200, 500};
}

/// Fig. 6: error profile s(t), γ(t), l(t).
FigureDraw ErrorProfileFigure(const ReportInputs& in, const FigureContext& ctx) {
  std::string profile_source;
  errormodel::ErrorProfile fine;
  if (in.learned) {
    fine = *in.learned;
    profile_source = "learned (error_model.json)";
  } else {
    fine = errormodel::SyntheticErrorProfile(ctx.scenario, in.nominal);
    profile_source = "synthetic ([synthetic_error], as the synthesis used)";
  }
  std::vector<std::vector<double>> pf, steps, ustep;
  for (size_t i = 0; i < fine.t.size(); ++i) pf.push_back({fine.t[i], fine.s[i], fine.gamma[i], fine.l[i]});
  auto stair = [&](const Funnel& fu, std::vector<std::vector<double>>* out) {
    for (size_t k = 0; k + 1 < fu.t.size(); ++k) {
      const double g = std::max(0.0, fu.l[k] - fu.safe_set_radius * fu.s[k]);
      out->push_back({fu.t[k], fu.s[k], g, fu.l[k]});
      out->push_back({fu.t[k + 1], fu.s[k], g, fu.l[k]});
    }
  };
  stair(in.funnel, &steps);
  {
    // The uniform baseline's one s and one l (ErrorProfile::Uniform, as synthesize used them).
    const errormodel::ErrorProfile u = fine.Uniform();
    ustep.push_back({ctx.T0, u.s[0], u.gamma[0], u.l[0]});
    ustep.push_back({ctx.T, u.s[0], u.gamma[0], u.l[0]});
  }
  const std::string fpf = ctx.gp.Data("profile.dat", pf), fst = ctx.gp.Data("steps.dat", steps), fus = ctx.gp.Data("usteps.dat", ustep);
  // Per-sample errors of the learned model (error_samples.csv of rcvs errmodel), when present.
  std::vector<std::vector<double>> s1_pts, s2_in, s2_out;
  for (const ErrorSample& e : in.error_samples) {
    const std::vector<double> row = {e.t, e.eta_norm, e.e_norm, e.bound > 0 ? e.e_norm / e.bound : 0.0};
    if (e.fit) {
      s1_pts.push_back(row);
    } else {
      (e.e_norm <= e.bound ? s2_in : s2_out).push_back(row);
    }
  }
  const bool scatter = !s1_pts.empty() && !s2_in.empty();
  const bool lipschitz = in.method == "lipschitz" || !in.learned;
  std::string body = TimeMultiplot(ctx, scatter ? "2,3" : "1,3",
                                   "Perception error bound |De| <= s(t)|Dη| + l(t)  (" + Literal(profile_source) + ")");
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
    const std::string f1 = ctx.gp.Data("err_s1.dat", s1_pts), f2 = ctx.gp.Data("err_s2.dat", s2_in);
    const std::string f3 = s2_out.empty() ? std::string() : ctx.gp.Data("err_s2_out.dat", s2_out);
    auto outliers = [&](const std::string& cols) {
      return f3.empty() ? std::string() : ", " + f3 + " using " + cols + " with points pt 2 ps 0.9 lc rgb '#c03030' title 'S2 not covered'";
    };
    body += "set title 'errors around the nominal (paper Fig. 6)'\nset xlabel '|Dη| [-]'\nset ylabel '|De| [-]'\n"
            "set autoscale x\nset xrange [0:*]\nset autoscale y\nset yrange [0:*]\nset key top left\n";
    body += "plot " + f1 + " using 2:3 with points pt 7 ps 0.25 lc rgb '#9aa5b1' title 'S1 (fit)', " + f2 +
            " using 2:3 with points pt 7 ps 0.35 lc rgb '#4a6fa5' title 'S2 (held out)'" + outliers("2:3") + "\n";
    body += "set title '|De| over time'\nset xlabel 't [s]'\nset xrange [" + FormatFull(ctx.T0) + ":" + FormatFull(ctx.T) +
            "]\nset ylabel '|De| [-]'\n";
    body += "plot " + f1 + " using 1:3 with points pt 7 ps 0.25 lc rgb '#9aa5b1' title 'S1', " + f2 +
            " using 1:3 with points pt 7 ps 0.35 lc rgb '#4a6fa5' title 'S2'" + outliers("1:3") + ", " + fpf +
            " using 1:($2*" + FormatFull(in.funnel.safe_set_radius) + "+$4) with lines lw 2 lc rgb '#1b2f4f' title 's(t) r + l(t)'\n";
    body += "set title 'S2 coverage: |De| / (s|Dη| + l) (<= 1 covered)'\nset ylabel 'ratio [-]'\nset yrange [0:*]\n";
    body += "plot " + f2 + " using 1:4 with points pt 7 ps 0.35 lc rgb '#4a6fa5' title 'S2'" + outliers("1:4") +
            ", 1 with lines dt 2 lc rgb '#c03030' title 'bound'\n";
  }
  body += "unset multiplot\n";
  const std::string construction =
      !in.learned ? "the synthetic profile of [synthetic_error] (gamma = max(0, l - r s))"
      : lipschitz
          ? "the paper's construction (lipschitz, Sect. II.B): s(t) = safety × the largest slope "
            "|e(x) - e(x_d)|/|x - x_d| over the stamp's S1 samples, l(t) = r s(t) + gamma(t)"
          : "the envelope fit (docs/errormodel.md): (s, l) = safety × the tightest affine bound |De| <= s|Dη| + l over "
            "the stamp's S1 samples, tightest at |Dη| = w r";
  return {"The error bound of paper Sect. II.B in the scaled norm of the synthesis (r = " + Fmt("%g", in.funnel.safe_set_radius) +
              "), from " + construction + ". Source: " + profile_source +
              ". Dashed: the per-interval maxima the state-dependent funnel's LMIs use (funnel.json nodes[].s, l); "
              "orange: the uniform baseline (one s, one l for the whole horizon)." +
              (scatter ? " Bottom: every S1 and S2 sample of the composed map (error_samples.csv): the error against "
                         "the deviation, over time with the bound at |Dη| = r, and the held-out S2 samples' ratio to "
                         "their bound."
                       : ""),
          body, 1200, scatter ? 800 : 430};
}

/// Fig. 7a: funnel on each state with Monte Carlo trajectories.
FigureDraw FunnelStates(const ReportInputs& in, const FigureContext& ctx) {
  const std::vector<double> tf = NominalTimes(in.nominal);
  std::vector<std::vector<double>> rows;
  for (size_t k = 0; k < tf.size(); ++k) {
    const Vec6 x = in.nominal.samples[k].AttitudeState();
    const Mat6 Q = in.funnel.QAt(tf[k]);
    std::vector<double> row = {tf[k]};
    for (int i = 0; i < 6; ++i) row.push_back(x[i]);
    AppendBand(x, Q.diagonal().cwiseSqrt(), &row);
    rows.push_back(row);
  }
  const std::string ff = ctx.gp.Data("funnel.dat", rows);
  const auto mc = WriteCampaignData(in, ctx, /*control=*/false);
  std::string body = TimeMultiplot(ctx, "2,3",
                                   "Funnel projected on each state: x^{nom}_i(t) ± (Q_{ii}(t))^{1/2}, "
                                   "physical units, with Monte Carlo trajectories");
  for (int i = 0; i < 6; ++i) {
    const std::string c = std::to_string(i + 2), lo = std::to_string(i + 8), hi = std::to_string(i + 14);
    body += "set title " + GnuplotQuote(kStateName[i]) + " noenhanced\nset ylabel " + GnuplotQuote(kStateLabel[i]) + "\n";
    body += std::string(i == 0 ? "set key top right\n" : "unset key\n");
    body += "plot " + ff + " using 1:" + lo + ":" + hi + " with filledcurves fc rgb '#c6d8ef' fs solid 0.8 title 'funnel E_Q(t)'" +
            CampaignPlots(in, mc, i + 2) + ", " + ff + " using 1:" + c + " with lines lw 1.8 lc rgb 'black' title 'nominal'\n";
  }
  body += "unset multiplot\n";
  std::string mc_text = in.trajectories.empty() ? "no Monte Carlo trajectories (mc_trajectories.csv absent)" : "";
  for (const auto& [name, runs] : in.trajectories) {
    mc_text += (mc_text.empty() ? "" : "; ") + std::to_string(runs.size()) + " kept runs of the '" + name + "' campaign";
  }
  return {"Band: the nominal x̄_i(t) ± sqrt(Q_ii(t)) with Q(t) the first-order hold of funnel.json nodes[].Q "
          "(physical: MRP and rad/s; the scaled funnel is D Q D with D = diag(scaling)). Black: the nominal. "
          "Thin lines: closed-loop Monte Carlo trajectories from verify (" + mc_text + ").",
          body, 1200, 720};
}

/// Fig. 7b: control ellipsoid projections with control histories.
FigureDraw ControlEllipsoids(const ReportInputs& in, const FigureContext& ctx) {
  const double u_max = ctx.scenario.constraints.u_max_Nm;
  const std::vector<double> tf = NominalTimes(in.nominal);
  std::vector<std::vector<double>> rows;
  for (size_t k = 0; k < tf.size(); ++k) {
    const Vec3 u = in.nominal.samples[k].u_B;
    const Mat3 KQK = in.funnel.FeedbackRangeAt(tf[k]);  // K(t) Q(t) K(t)ᵀ
    const Mat3 R = in.funnel.RAt(tf[k]);
    std::vector<double> row = {tf[k]};
    for (int i = 0; i < 3; ++i) row.push_back(u[i]);
    AppendBand(u, KQK.diagonal().cwiseMax(0.0).cwiseSqrt(), &row);
    AppendBand(u, R.diagonal().cwiseSqrt(), &row);
    rows.push_back(row);
  }
  const std::string ff = ctx.gp.Data("control.dat", rows);
  const auto mc = WriteCampaignData(in, ctx, /*control=*/true);
  std::string body = TimeMultiplot(ctx, "1,3",
                                   "Control ellipsoid projections: u^{nom}_i(t) ± ((KQK^T)_{ii})^{1/2} "
                                   "and the R_{max} bound, with Monte Carlo control histories") +
                     "set yrange [" + FormatFull(-1.2 * u_max) + ":" + FormatFull(1.75 * u_max) + "]\n";
  for (int i = 0; i < 3; ++i) {
    const std::string c = std::to_string(i + 2), lo = std::to_string(i + 5), hi = std::to_string(i + 8),
                      rlo = std::to_string(i + 11), rhi = std::to_string(i + 14);
    body += "set title 'u_B_" + std::to_string(i + 1) + "' noenhanced\nset ylabel 'torque [N m]'\n";
    body += std::string(i == 0 ? "set key top left horizontal maxrows 3 width -2\n" : "unset key\n");
    body += "plot " + ff + " using 1:" + lo + ":" + hi + " with filledcurves fc rgb '#c6d8ef' fs solid 0.8 title 'K E_Q(t)', " +
            FormatFull(u_max) + " with lines dt 3 lw 1.5 lc rgb '#c03030' title 'torque limit', " + FormatFull(-u_max) +
            " with lines dt 3 lw 1.5 lc rgb '#c03030' notitle, " +
            ff + " using 1:" + rlo + " with lines dt 2 lw 1.5 lc rgb '#1b2f4f' title 'E_{R_{max}}(t)', " + ff +
            " using 1:" + rhi + " with lines dt 2 lw 1.5 lc rgb '#1b2f4f' notitle" + CampaignPlots(in, mc, i + 2) + ", " + ff +
            " using 1:" + c + " with lines lw 1.8 lc rgb 'black' title 'nominal'\n";
  }
  body += "unset multiplot\n";
  return {"Band: ū_i(t) ± sqrt((K Q Kᵀ)_ii(t)) = ± sqrt((Y Q⁻¹ Yᵀ)_ii) with first-order-hold Q, Y (the "
          "certified feedback range, physical N·m); dashed: ū_i ± sqrt(R_max,ii) (Eq. 38, the torque-box "
          "ellipsoid; torque limit ±" + Fmt("%g N m", u_max) + "; R_max is known at the nodes and drawn first-order "
              "hold around the fine nominal, so between nodes it can poke past the limit). Thin lines: Monte Carlo "
              "torque commands.",
          body, 1200, 450};
}

/// Fig. 8: γ-iteration history.
FigureDraw GammaIteration(const ReportInputs& in, const FigureContext& ctx) {
  // Every Q-problem of the γ-iteration in order; a record with iteration 0 starts an attempt
  // (the μ search restarts Algorithm 1 with another μ; its note says which).
  std::vector<std::vector<double>> rows, failed;
  std::string labels;
  int attempts = 0;
  for (size_t i = 0; i < in.funnel.history.size(); ++i) {
    const funnel::IterationRecord& h = in.funnel.history[i];
    const double x = static_cast<double>(i + 1);
    rows.push_back({x, h.kappa, h.kappa_original, h.gamma_max, static_cast<double>(h.iteration)});
    if (!sdp::HasSolution(h.status)) failed.push_back({x, 0.0});
    if (h.iteration == 0) {
      ++attempts;
      labels += "set arrow from " + FormatFull(x - 0.5) + ", graph 0 to " + FormatFull(x - 0.5) +
                ", graph 1 nohead dt 3 lc rgb '#888888'\n";
      if (std::isfinite(h.mu)) {  // the record opens a μ (paper) or α (iss) candidate
        const char* name = in.funnel.formulation == Formulation::kIss ? "α = " : "μ = ";
        labels += "set label " + GnuplotQuote(name + Fmt("%g", h.mu)) + " at " +
                  FormatFull(x - 0.4) + ", graph 0.95 font ',8' tc rgb '#555555'\n";
      }
    }
  }
  const std::string fh = ctx.gp.Data("history.dat", rows);
  const std::string ffail = failed.empty() ? "" : ctx.gp.Data("history_failed.dat", failed);
  const double kappa_tol = ctx.scenario.synthesis.kappa_tol;
  std::string body = Common() + "set multiplot layout 1,2 title " +
                     GnuplotQuote(std::string("γ-iteration (Algorithm 1): ") +
                                  (in.funnel.converged ? "converged" : "NOT converged") + "; " +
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
  return {"Every Q-problem of Algorithm 1 in order (funnel.json kappa_history; dotted lines separate the attempts of "
          "the μ search): the fill ratio kappa = min_i sqrt(Q_ii/Qbound_ii) against the contracted bound (the "
          "convergence test, tolerance synthesis.kappa_tol = " + Fmt("%g", kappa_tol) +
              ") and against the original Q_max of paper Eq. 38 (docs/theory.md item 4), and the largest "
              "M-problem gamma. Red crosses: Q-problems that did not solve (their kappa is recorded as 0).",
          body, 1200, 430};
}

/// State-dependent vs uniform funnels.
FigureDraw FunnelVsUniform(const ReportInputs& in, const FigureContext& ctx) {
  const std::string ratio_text = EntryVolumeRatioText(in.funnel, in.uniform);
  std::vector<std::vector<double>> rows;
  for (double t : NominalTimes(in.nominal)) {
    const Mat6 Q = in.funnel.QAt(t);
    const Mat6 U = in.uniform.HasNodes() ? in.uniform.QAt(t) : Mat6::Zero();
    std::vector<double> row = {t};
    for (int i = 0; i < 6; ++i) row.push_back(std::sqrt(Q(i, i)));
    for (int i = 0; i < 6; ++i) row.push_back(std::sqrt(U(i, i)));
    for (int i = 0; i < 6; ++i) row.push_back(-std::sqrt(Q(i, i)));
    for (int i = 0; i < 6; ++i) row.push_back(-std::sqrt(U(i, i)));
    rows.push_back(row);
  }
  const std::string ff = ctx.gp.Data("compare.dat", rows);
  std::string body = TimeMultiplot(ctx, "2,3",
                                   "State-dependent vs uniform error model: funnel half-widths ±(Q_{ii}(t))^{1/2} "
                                   "(entry volume ratio: " + ratio_text + ")");
  for (int i = 0; i < 6; ++i) {
    const std::string a = std::to_string(i + 2), b = std::to_string(i + 8), na = std::to_string(i + 14),
                      nb = std::to_string(i + 20);
    body += "set title " + GnuplotQuote(std::string("deviation of ") + kStateName[i]) + " noenhanced\nset ylabel " +
            GnuplotQuote(std::string("δ") + kStateLabel[i]) + "\n";
    body += std::string(i == 0 ? "set key bottom right opaque\n" : "unset key\n");
    body += "plot " + ff + " using 1:" + na + ":" + a + " with filledcurves fc rgb '#c6d8ef' fs solid 0.8 title 'state-dependent'" +
            (in.uniform.HasNodes() ? ", " + ff + " using 1:" + b + " with lines lw 2 lc rgb '#e07b00' title 'uniform', " + ff +
                                      " using 1:" + nb + " with lines lw 2 lc rgb '#e07b00' notitle\n"
                                : std::string("\n"));
  }
  body += "unset multiplot\n";
  return {"The funnel's half-width sqrt(Q_ii(t)) around the nominal for the state-dependent error model (funnel.json, "
          "band) and the uniform baseline with one s and one l for the whole horizon (funnel_uniform.json, lines). " +
              (in.uniform.HasNodes()
                   ? "Entry volume ratio (det Q_sd(t0) / det Q_uniform(t0))^(1/6) = " + ratio_text + "."
                   : std::string("The uniform baseline is infeasible: no funnel exists with its one s and one l "
                                 "(funnel_uniform.json: converged = false, its message names the binding constraint "
                                 "families), so only the state-dependent funnel is drawn.")),
          body, 1200, 720};
}

/// Fig. 9: pointing error vs time, the certified law and the uncertified baseline.
FigureDraw PointingError(const ReportInputs& in, const FigureContext& ctx) {
  // The boresight–target angle of the true attitude σ̄(t) + δσ of every kept run; the log scale
  // needs a floor (the nominal reaches ~1e-14 deg).
  const double floor_deg = 1e-3;
  auto angle = [&](double t, const Vec3& sigma) { return std::max(floor_deg, ctx.guidance.PointingErrorDeg(sigma, t)); };
  std::vector<std::vector<double>> nom;
  for (const auto& smp : in.nominal.samples) nom.push_back({smp.t, angle(smp.t, smp.AttitudeState().head<3>())});
  std::string plots = "plot " + ctx.gp.Data("pointing_nominal.dat", nom) +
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
    const auto it = in.trajectories.find(st.campaign);
    if (it == in.trajectories.end()) continue;
    std::vector<std::vector<double>> rows;
    for (const McRun& r : it->second) {
      for (size_t i = 0; i < r.t.size(); ++i) {
        const double t = std::clamp(r.t[i], ctx.T0, ctx.T);
        rows.push_back({r.t[i], angle(t, Vec3(ctx.interp.State(t).head<3>() + r.eta[i].head<3>()))});
      }
      rows.push_back({});
    }
    plots += ", " + ctx.gp.Data(std::string("pointing_") + st.campaign + ".dat", rows) + " using 1:2 with lines lw 0.8 lc rgb '" +
             st.color + "' title " + GnuplotQuote(std::string(st.title) + " (" + std::to_string(it->second.size()) + " runs)");
    shown += std::string(shown.empty() ? "" : ", ") + st.campaign;
  }
  const double bound = in.verify.terminal_pointing.bound_deg;
  plots += ", " + ctx.gp.Data("pointing_bound.dat", {{ctx.T, bound}}) + " using 1:2 with points pt 9 ps 2 lc rgb '#c03030' title " +
           GnuplotQuote("certified terminal bound over E_Q(t_f): " + Fmt("%.2f deg", bound));
  const std::string bound_text = "the triangle at t_f is the certified terminal pointing bound (verify.json terminal_pointing), "
                                 "the largest boresight–target angle over E_Q(t_f)";
  const std::string body = Common() + "set title " + GnuplotQuote("Pointing error: angle between the boresight and the target") +
                           "\nset xlabel 't [s]'\nset ylabel 'pointing error [deg]'\nset logscale y\nset yrange [" +
                           FormatFull(floor_deg) + ":*]\nset xrange [" + FormatFull(ctx.T0) + ":" + FormatFull(ctx.T) +
                           "]\nset key top right\n" + plots + "\n";
  return {"The boresight–target angle of the true attitude along the kept runs of mc_trajectories.csv (" +
              (shown.empty() ? std::string("none: mc_trajectories.csv absent or empty") : shown) +
              "): the certified law u = u_nom + K(t) y with the CNN + gyro estimate in the loop (blue), the "
              "uncertified nominal tracking law on the same estimate, same starts and noise (orange, "
              "verify.vision_baseline), and the certified law with model errors on the error bound (grey); the "
              "black line is the nominal with the exact state; " + bound_text +
              ". Values below " + Fmt("%g", floor_deg) + " deg are drawn at that floor.",
          body, 1200, 640};
}

}  // namespace

const std::vector<FigureSpec>& FigureRegistry() {
  static const std::vector<FigureSpec> registry = {
      {"fig3_sample_images", "Fig. 3 — sample rendered images", SampleImages},
      {"fig5_camera_frame", "Fig. 5 — nominal trajectory in the camera frame", CameraFrame},
      {"fig6_error_profile", "Fig. 6 — perception error profile", ErrorProfileFigure},
      {"fig7a_funnel_states", "Fig. 7a — funnel projections on each state", FunnelStates},
      {"fig7b_control", "Fig. 7b — control ellipsoid projections", ControlEllipsoids},
      {"fig8_gamma_iteration", "Fig. 8 — γ-iteration history", GammaIteration},
      {"fig_funnel_vs_uniform", "State-dependent vs uniform funnel", FunnelVsUniform},
      {"fig9_pointing_error", "Fig. 9 — pointing error vs time, certified and uncertified law", PointingError},
  };
  return registry;
}

}  // namespace rcvs::report::internal
