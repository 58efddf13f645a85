#include "funnel/certificate.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "funnel/design_search.h"

namespace rcvs::funnel {

nlohmann::json BoundMarginsToJson(const std::array<double, 4>& m) {
  nlohmann::json j = nlohmann::json::object();
  j["scalar"] = m[0];
  for (int c = 0; c < errormodel::kNumErrorChannels; ++c) j[errormodel::ErrorChannelName(c)] = m[static_cast<size_t>(c) + 1];
  return j;
}

std::array<double, 4> BoundMarginsFromJson(const nlohmann::json& j, const std::string& src) {
  std::array<double, 4> m{};
  if (!j.is_object()) throw InputError(src + ": not an object");
  for (int b = 0; b < 4; ++b) {
    const char* key = b == 0 ? "scalar" : errormodel::ErrorChannelName(b - 1);
    const double v = JsonNumber(j, key, src);
    if (!(v >= 1.0) || !std::isfinite(v)) throw InputError(src + "." + key + ": " + FormatFull(v) + " is not a finite margin >= 1");
    m[static_cast<size_t>(b)] = v;
  }
  return m;
}

nlohmann::json UncertaintyToJson(const UncertaintyConfig& u) {
  return {{"inertia_fraction", u.inertia_fraction}, {"gravity_gradient", u.gravity_gradient},
          {"torque_residual_Nm", u.torque_residual_Nm}, {"actuator_scale", u.actuator_scale},
          {"actuator_bias_Nm", u.actuator_bias_Nm}, {"latency_s", u.latency_s}, {"dropped_frames", u.dropped_frames}};
}

UncertaintyConfig UncertaintyFromJson(const nlohmann::json& j, const std::string& src) {
  if (!j.is_object()) throw InputError(src + ": not an object");
  UncertaintyConfig u;
  u.inertia_fraction = JsonNumber(j, "inertia_fraction", src);
  u.gravity_gradient = JsonBool(j, "gravity_gradient", src);
  u.torque_residual_Nm = JsonNumber(j, "torque_residual_Nm", src);
  u.actuator_scale = JsonNumber(j, "actuator_scale", src);
  u.actuator_bias_Nm = JsonNumber(j, "actuator_bias_Nm", src);
  u.latency_s = JsonNumber(j, "latency_s", src);
  const double k = JsonNumber(j, "dropped_frames", src);
  if (!(k >= 0.0 && k <= 100.0 && k == std::floor(k))) throw InputError(src + ".dropped_frames: " + FormatFull(k) + " is not a whole number 0-100");
  u.dropped_frames = static_cast<int>(k);
  for (const auto& [key, v] : {std::pair<const char*, double>{"inertia_fraction", u.inertia_fraction},
                               {"torque_residual_Nm", u.torque_residual_Nm}, {"actuator_scale", u.actuator_scale},
                               {"actuator_bias_Nm", u.actuator_bias_Nm}, {"latency_s", u.latency_s}}) {
    if (!(v >= 0.0) || !std::isfinite(v)) throw InputError(src + "." + key + ": " + FormatFull(v) + " is not a finite value >= 0");
  }
  return u;
}

using nlohmann::json;

namespace {
json Mat(const MatX& m) {
  json rows = json::array();
  for (int i = 0; i < m.rows(); ++i) {
    json r = json::array();
    for (int j = 0; j < m.cols(); ++j) r.push_back(m(i, j));
    rows.push_back(r);
  }
  return rows;
}
json Vec(const VecX& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}
const json& Nodes(const FunnelProblem& p, const json& j, const std::string& src) {
  const json& nodes = JsonMember(j, "nodes", src);
  if (!nodes.is_array() || static_cast<int>(nodes.size()) != p.num_nodes()) {
    throw InputError(src + ": has " + std::to_string(nodes.is_array() ? nodes.size() : 0) + " nodes, the scenario has " +
                     std::to_string(p.num_nodes()));
  }
  return nodes;
}
}  // namespace

Mat6 QToPhysical(const FunnelProblem& p, const Mat6& Q) {
  const Mat6 Di = p.D().inverse();
  return Di * Q * Di;
}
MatX YToPhysical(const FunnelProblem& p, const MatX& Y) { return p.Du().inverse() * Y * p.D().inverse(); }
Mat3 RToPhysical(const FunnelProblem& p, const Mat3& R) {
  const Mat3 Dui = p.Du().inverse();
  return Dui * R * Dui;
}

json FunnelToJson(const FunnelProblem& p, const FunnelSynthesis& fs, const guidance::NominalTrajectory& nominal) {
  const auto& sol = fs.solution;
  const auto& c = sol.constants;
  json j;
  j["format"] = "rcvs.funnel/3";
  j["coordinates"] =
      "Q, Y, K, Q_max, Q_bound, R_max, A, B, sigma/omega/u_nom and the nominal table are physical (MRP, rad/s, N m). "
      "E, F, G, G_tilde, gamma, gamma_e, s, l, mu, C_mu, q_lo, nu, beta and the multipliers refer to the scaled "
      "coordinates eta~ = diag(scaling) eta, xi~ = diag(control_scaling) xi. Between nodes Q, Y, A are first-order "
      "hold and K(t) = Y(t) Q(t)^-1; the nominal between nodes is the cubic Hermite interpolation of the 'nominal' table.";
  j["inertia"] = Mat(p.scenario().ego.inertia_kg_m2);
  j["scaling"] = Vec(p.D().diagonal());
  j["control_scaling"] = Vec(p.Du().diagonal());
  // The decrease condition's form (docs/theory.md § Bounded-disturbance form): "iss" pays the
  // offsets from offset_budget (α, 1/s) and has mu = 0; "paper" keeps the μ-ball.
  j["formulation"] = std::string(EnumName(c.formulation));
  j["offset_budget"] = c.offset_budget;
  j["mu"] = c.mu;
  j["C_mu"] = Mat(c.C_mu);
  // Every perception bound the constants use is the calibrated one × error_margin.
  j["error_margin"] = c.error_scale;
  // Each bound's own margin on top of it (synthesis.margin_*, or the design flights' choice).
  j["bound_margins"] = BoundMarginsToJson(p.bound_margins());
  j["uncertainty"] = UncertaintyToJson(p.scenario().uncertainty);
  j["entry_fraction"] = p.scenario().synthesis.entry_fraction;
  if (std::isfinite(fs.entry_max_log_det_Q0)) j["entry_max_log_det_Q0_scaled"] = fs.entry_max_log_det_Q0;
  j["nonlinearity_channel"] = std::string(EnumName(p.channel()));
  j["gain_schedule"] = std::string(EnumName(p.gain_schedule()));
  j["terminal_pointing_deg"] = p.scenario().synthesis.terminal_pointing_deg;
  j["E"] = Mat(p.E());
  j["F"] = Mat(p.F());
  j["G"] = Mat(p.G());
  j["G_tilde"] = Mat(p.G_tilde());
  j["lambda_V"] = c.lambda_V;
  // The real world's input channel ε (docs/theory.md § The real world in the proof).
  j["input_gain"] = c.input_gain;
  j["eps_setting"] = c.eps_setting;
  j["k_bar"] = c.k_bar;
  j["converged"] = fs.converged;
  j["message"] = fs.message;
  j["error_model"] = p.errors().source;
  j["safe_set_radius"] = p.scenario().scaling.safe_set_radius;
  // The certified law holds each measurement for at most this long (docs/theory.md
  // § Sampled-data feedback); 0: continuous-time feedback.
  j["control_period_s"] = p.control_period();
  json hist = json::array();
  for (const auto& r : fs.history) {
    hist.push_back({{"iteration", r.iteration}, {"kappa", r.kappa}, {"kappa_original", r.kappa_original},
                    {"gamma_max", r.gamma_max}, {"gamma", r.gamma}, {"gamma_sampled", r.gamma_sampled}, {"log_det_Q0_scaled", r.log_det_Q0},
                    {"status", to_string(r.status)}, {"qproblem_seconds", r.qproblem_seconds},
                    {"mproblem_seconds", r.mproblem_seconds}, {"solver_iterations", r.solver_iterations},
                    {"note", r.note}});
    if (std::isfinite(r.mu)) hist.back()["mu"] = r.mu;
  }
  j["kappa_history"] = hist;
  json mus = json::array();
  for (const auto& m : fs.mu_search) mus.push_back({{"mu", m.mu}, {"status", to_string(m.status)}, {"log_det_Q0_scaled", m.log_det_Q0}});
  j["mu_search"] = mus;
  json channels = json::array();
  for (const auto& c : fs.channel_search) {
    channels.push_back({{"channel", std::string(EnumName(c.channel))}, {"gain_schedule", std::string(EnumName(c.gain))},
                        {"terminal_pointing_bound_deg", c.terminal_bound_deg}, {"converged", c.converged},
                        {"log_det_Q0_scaled", c.log_det_Q0}, {"message", c.message}, {"seconds", c.seconds}});
  }
  j["channel_search"] = channels;
  j["solver"] = {{"name", fs.backend},
                 {"status", std::string(to_string(sol.result.status))},
                 {"phase", sol.result.backend_phase},
                 {"iterations", sol.result.iterations},
                 {"solve_time_s", sol.result.solve_time_s},
                 {"gap", sol.result.gap},
                 {"max_violation", sol.result.max_violation},
                 {"total_seconds", fs.seconds}};
  // Fine nominal table (every nominal.csv row): exact x̄(t), ū(t) between nodes.
  json nom = {{"t", json::array()}, {"sigma_BN", json::array()}, {"omega_BN_B", json::array()}, {"u_B", json::array()}};
  for (const auto& row : nominal.samples) {
    nom["t"].push_back(row.t);
    nom["sigma_BN"].push_back(Vec(row.sigma_BN));
    nom["omega_BN_B"].push_back(Vec(row.omega_BN_B));
    nom["u_B"].push_back(Vec(row.u_B));
  }
  j["nominal"] = nom;
  json nodes = json::array();
  const int n = p.num_nodes();
  for (int k = 0; k < n; ++k) {
    const auto& node = p.nodes()[k];
    const int jv = std::min(k, n - 2);  // interval starting at k (the last node repeats the last interval)
    json o;
    o["t"] = node.t;
    o["sigma_nom"] = Vec(node.sigma_nom);
    o["omega_nom"] = Vec(node.omega_nom);
    o["u_nom"] = Vec(node.u_nom);
    o["A"] = Mat(node.A_phys);
    o["B"] = Mat(p.B_phys());
    o["Q"] = Mat(QToPhysical(p, sol.Q[k]));
    o["Y"] = Mat(YToPhysical(p, sol.Y[k]));
    o["K"] = Mat(p.fixed_gain() ? node.K_fixed_phys : MatX(YToPhysical(p, sol.Y[k]) * QToPhysical(p, sol.Q[k]).inverse()));
    o["Q_max"] = Mat(QToPhysical(p, fs.original[k].Q_max));
    o["Q_bound"] = Mat(QToPhysical(p, fs.bound[k]));
    o["R_max"] = Mat(RToPhysical(p, fs.original[k].R_max));
    o["gamma"] = sol.gamma[jv];  // the rigorous bound (docs/theory.md § Rigorous γ)
    if (jv < static_cast<int>(fs.mproblem.gamma.size())) o["gamma_sampled"] = fs.mproblem.gamma[jv];
    if (jv < static_cast<int>(fs.remainder.size())) {
      const RemainderBound& rb = fs.remainder[jv];
      o["gamma_terms"] = {{"linearisation", rb.linearisation}, {"higher_order", rb.higher_order},
                          {"defect", rb.defect}, {"disturbance", rb.disturbance}, {"gamma_direct", rb.gamma_direct},
                          {"sigma_nom_max", rb.sigma_nom_max}, {"omega_nom_max", rb.omega_nom_max},
                          {"rho_sigma", rb.rho_sigma}, {"rho_omega", rb.rho_omega}};
    }
    o["gamma_e"] = c.k_bar;
    o["s"] = p.intervals()[jv].s;
    o["l"] = p.intervals()[jv].l;
    o["tau"] = sol.multipliers[jv].tau;
    o["tau_e"] = sol.multipliers[jv].tau_e;
    o["alpha"] = sol.multipliers[jv].alpha;
    o["lambda"] = sol.multipliers[jv].lambda;
    // Formulation "iss": β (the LMI gain's offset), β_d and the interval's defect offset d̄.
    o["offset"] = sol.multipliers[jv].offset;
    o["defect_multiplier"] = sol.multipliers[jv].defect;
    o["defect_bound"] = c.defect[jv];
    o["input_error_slope"] = jv < static_cast<int>(c.input_error_slope.size()) ? c.input_error_slope[jv] : 0.0;
    if (c.input_gain > 0.0) {
      // The input channel's own multipliers τ̃_u, τ̃_w (docs/theory.md § The real world in the proof).
      o["tau_input"] = sol.multipliers[jv].tau_input;
      o["tau_input_error"] = sol.multipliers[jv].tau_input_error;
    }
    o["eps"] = c.eps[jv];
    o["beta"] = c.beta[k];
    o["beta_interval"] = c.beta_interval[jv];
    o["q_lo"] = c.q_lo[k];
    o["nu"] = c.nu[k];
    o["s_q"] = c.s_q[jv];
    o["R"] = c.R[jv];
    {
      // The hold's drift bound and the error bound it gives the feedback (s, l, per channel below).
      const SampledDataBound& hb = c.held[jv];
      o["hold"] = {{"h", hb.h}, {"a_sigma", hb.a_sigma}, {"a_omega", hb.a_omega}, {"g_sigma", hb.g_sigma},
                   {"g_omega", hb.g_omega}, {"defect", hb.defect}, {"a_cl", hb.a_cl}, {"b", hb.b}, {"c0", hb.c0},
                   {"phi", hb.phi}, {"c1", hb.c1}, {"p", hb.p}, {"q", hb.q}, {"p_sigma", hb.p_sigma},
                   {"q_sigma", hb.q_sigma}, {"p_omega", hb.p_omega}, {"q_omega", hb.q_omega}, {"s", hb.s}, {"l", hb.l}};
    }
    if (p.fixed_gain()) {
      // Per error channel (roll, line_of_sight, rate) of the interval starting at this node.
      const auto& iv = p.intervals()[jv];
      const auto& mu = sol.multipliers[jv];
      json ch = json::object();
      for (int e = 0; e < errormodel::kNumErrorChannels; ++e) {
        ch[errormodel::ErrorChannelName(e)] = {{"s", iv.s_c[e]}, {"l", iv.l_c[e]}, {"s_held", c.held[jv].s_c[e]},
                                   {"l_held", c.held[jv].l_c[e]}, {"eps", c.eps_c[jv][e]}, {"s_q", c.s_qc[jv][e]},
                                   {"R", c.R_c[jv][e]}, {"lambda", mu.lambda_c[e]}, {"alpha", mu.alpha_c[e]},
                                   {"offset", mu.offset_c[e]}};
      }
      o["error_channels"] = ch;
      o["channel_basis"] = Mat(iv.basis);
      o["basis_rotation"] = iv.basis_rotation;
      o["ctrl_shrink"] = Vec(c.ctrl_shrink[jv]);  // per torque axis x, y, z
    }
    nodes.push_back(o);
  }
  j["nodes"] = nodes;
  return j;
}

void WriteGainsCsv(std::ostream& os, const FunnelProblem& p, const QProblemSolution& sol) {
  os << "t";
  for (int i = 1; i <= 6; ++i)
    for (int j = 1; j <= 6; ++j) os << ",Q_" << i << j;
  for (int i = 1; i <= 3; ++i)
    for (int j = 1; j <= 6; ++j) os << ",Y_" << i << j;
  if (p.fixed_gain()) {  // the certified law interpolates K itself (include/rcvs/gain_schedule.h)
    for (int i = 1; i <= 3; ++i)
      for (int j = 1; j <= 6; ++j) os << ",K_" << i << j;
  }
  // A at the node and the constant B: the prediction between camera frames (docs/theory.md
  // § Sampled-data feedback; GainSchedule::Predict).
  for (int i = 1; i <= 6; ++i)
    for (int j = 1; j <= 6; ++j) os << ",A_" << i << j;
  for (int i = 1; i <= 6; ++i)
    for (int j = 1; j <= 3; ++j) os << ",B_" << i << j;
  os << "\n";
  for (int k = 0; k < p.num_nodes(); ++k) {
    const Mat6 Q = QToPhysical(p, sol.Q[k]);
    const MatX Y = YToPhysical(p, sol.Y[k]);
    os << FormatFull(p.nodes()[k].t);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) os << "," << FormatFull(Q(i, j));
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 6; ++j) os << "," << FormatFull(Y(i, j));
    if (p.fixed_gain()) {
      const MatX& K = p.nodes()[k].K_fixed_phys;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 6; ++j) os << "," << FormatFull(K(i, j));
    }
    const Mat6& A = p.nodes()[k].A_phys;
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) os << "," << FormatFull(A(i, j));
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 3; ++j) os << "," << FormatFull(p.B_phys()(i, j));
    os << "\n";
  }
}

json GainsToJson(const FunnelProblem& p, const QProblemSolution& sol) {
  json j;
  j["format"] = "rcvs.gains/1";
  j["law"] = p.fixed_gain()
                 ? "u(t, y) = u_nom(t) + K(t) y, K(t) first-order hold of the nodes' K (fixed gain: the nominal tracking "
                   "law linearised at the nominal); u_nom(t) linear between the rows of nominal.csv; "
                   "y = [sigma_hat - sigma_nom; omega_hat - omega_nom]"
                 : "u(t, y) = u_nom(t) + K(t) y, K(t) = Y(t) Q(t)^-1 with Q, Y first-order hold between nodes; "
                   "u_nom(t) linear between the rows of nominal.csv; y = [sigma_hat - sigma_nom; omega_hat - omega_nom]";
  j["gain_schedule"] = std::string(EnumName(p.gain_schedule()));
  // Between camera frames y is predicted, not held (docs/theory.md § Sampled-data feedback).
  j["control_period_s"] = p.control_period();
  j["between_frames"] =
      "y(t_k) = the frame's measurement; for t_k <= t < t_k+1: dy/dt = (A(t) + B K(t)) y, A(t) first-order hold of the "
      "nodes' A, B below; frames at every node time and at most control_period_s apart (0: continuous-time feedback); "
      "with a latency or lost frames (funnel.json uncertainty) y is the last frame received, propagated from its exposure time t_k";
  j["B"] = Mat(p.B_phys());
  j["scaling"] = Vec(p.D().diagonal());
  j["control_scaling"] = Vec(p.Du().diagonal());
  json nodes = json::array();
  for (int k = 0; k < p.num_nodes(); ++k) {
    const auto& n = p.nodes()[k];
    const Mat6 Q = QToPhysical(p, sol.Q[k]);
    const MatX Y = YToPhysical(p, sol.Y[k]);
    Vec6 x;
    x << n.sigma_nom, n.omega_nom;
    const MatX K = p.fixed_gain() ? n.K_fixed_phys : MatX(Y * Q.inverse());
    nodes.push_back({{"t", n.t}, {"x_nom", Vec(x)}, {"u_nom", Vec(n.u_nom)}, {"K", Mat(K)}, {"Q", Mat(Q)}, {"Y", Mat(Y)},
                     {"A", Mat(n.A_phys)}});
  }
  j["nodes"] = nodes;
  return j;
}

namespace {
// The field checks of CheckFunnelJson: each throws the InputError of core/json_io.h.
std::string At(const std::string& where, const std::string& key, size_t i) {
  return JsonFieldName(where, key) + "[" + std::to_string(i) + "]";
}
// A number, or null where the writer records a value that is not finite (a failed solve's κ).
void NumberOrNull(const json& o, const std::string& key, const std::string& where) {
  const json& v = JsonMember(o, key, where);
  if (!v.is_null() && !v.is_number()) throw InputError(JsonFieldName(where, key) + ": not a number");
}
void Numbers(const json& o, const std::string& key, size_t n, const std::string& where) {
  const std::vector<double> v = JsonNumbers(o, key, where);
  if (v.size() != n) throw InputError(JsonFieldName(where, key) + ": expected " + std::to_string(n) + " numbers");
}
// A matrix of any shape (E, F, G depend on the channel): rows of equal length.
void AnyMatrix(const json& o, const std::string& key, const std::string& where) {
  const json& m = JsonArray(o, key, where);
  size_t cols = 0;
  for (const json& row : m) cols = std::max(cols, row.is_array() ? row.size() : 0);
  JsonMatrix(o, key, static_cast<int>(m.size()), static_cast<int>(cols), where);
}
// An array of objects, each checked by `each(object, "<where>.<key>[i]")`; absent allowed if optional.
template <class F>
void Records(const json& o, const std::string& key, const std::string& where, bool optional, F each) {
  if (optional && (!o.is_object() || !o.contains(key))) return;
  const json& a = JsonArray(o, key, where);
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_object()) throw InputError(At(where, key, i) + ": not an object");
    each(a[i], At(where, key, i));
  }
}
void Strings(const json& o, std::initializer_list<const char*> keys, const std::string& w) {
  for (const char* k : keys) JsonString(o, k, w);
}
void FiniteNumbers(const json& o, std::initializer_list<const char*> keys, const std::string& w) {
  for (const char* k : keys) JsonNumber(o, k, w);
}
void NumbersOrNull(const json& o, std::initializer_list<const char*> keys, const std::string& w) {
  for (const char* k : keys) NumberOrNull(o, k, w);
}

void CheckHistory(const json& h, const std::string& w) {
  JsonInteger(h, "iteration", w);
  NumbersOrNull(h, {"kappa", "kappa_original", "gamma_max", "log_det_Q0_scaled", "qproblem_seconds", "mproblem_seconds"}, w);
  for (const char* key : {"gamma", "gamma_sampled"}) {  // per interval (gamma_sampled empty before the first M-problem)
    const json& a = JsonArray(h, key, w);
    for (size_t i = 0; i < a.size(); ++i) {
      if (!a[i].is_null() && !a[i].is_number()) throw InputError(At(w, key, i) + ": not a number");
    }
  }
  JsonInteger(h, "solver_iterations", w);
  if (h.contains("status")) JsonString(h, "status", w);
  if (h.contains("note")) JsonString(h, "note", w);
  if (h.contains("mu")) JsonNumber(h, "mu", w);
}

void CheckNominalTable(const json& j, const std::string& src) {
  const json& nom = JsonObject(j, "nominal", src);
  const std::string w = JsonFieldName(src, "nominal");
  const size_t n = JsonNumbers(nom, "t", w).size();
  for (const char* key : {"sigma_BN", "omega_BN_B", "u_B"}) {
    const json& a = JsonArray(nom, key, w);
    if (a.size() != n) {
      throw InputError(JsonFieldName(w, "t") + ": " + std::to_string(n) + " entries, nominal." + key + " has " +
                       std::to_string(a.size()));
    }
    for (size_t i = 0; i < a.size(); ++i) {
      const json& v = a[i];
      if (!v.is_array() || v.size() != 3 || !std::all_of(v.begin(), v.end(), [](const json& x) {
            return x.is_number() && std::isfinite(x.get<double>());
          })) {
        throw InputError(At(w, key, i) + ": expected 3 numbers");
      }
    }
  }
}

void CheckNode(const json& o, const std::string& w, bool fixed_gain) {
  JsonNumber(o, "t", w);
  for (const char* key : {"sigma_nom", "omega_nom", "u_nom"}) Numbers(o, key, 3, w);
  JsonMatrix(o, "A", 6, 6, w);
  JsonMatrix(o, "B", 6, 3, w);
  JsonMatrix(o, "Q", 6, 6, w);
  JsonMatrix(o, "Y", 3, 6, w);
  JsonMatrix(o, "K", 3, 6, w);
  JsonMatrix(o, "Q_max", 6, 6, w);
  JsonMatrix(o, "Q_bound", 6, 6, w);
  JsonMatrix(o, "R_max", 3, 3, w);
  FiniteNumbers(o, {"gamma", "gamma_e", "s", "l", "tau", "tau_e", "alpha", "lambda", "eps", "beta", "beta_interval", "q_lo",
                    "nu", "s_q", "R", "offset", "defect_multiplier", "defect_bound"}, w);
  if (o.contains("gamma_sampled")) JsonNumber(o, "gamma_sampled", w);
  if (o.contains("gamma_terms")) {
    NumbersOrNull(JsonObject(o, "gamma_terms", w), {"linearisation", "higher_order", "defect", "gamma_direct",
                                                    "sigma_nom_max", "omega_nom_max", "rho_sigma", "rho_omega"},
                  JsonFieldName(w, "gamma_terms"));
  }
  FiniteNumbers(JsonObject(o, "hold", w), {"h", "a_sigma", "a_omega", "g_sigma", "g_omega", "defect", "a_cl", "b", "c0", "phi",
                                           "c1", "p", "q", "p_sigma", "q_sigma", "p_omega", "q_omega", "s", "l"},
                JsonFieldName(w, "hold"));
  if (!fixed_gain) return;
  const json& chans = JsonObject(o, "error_channels", w);
  const std::string wc = JsonFieldName(w, "error_channels");
  for (int e = 0; e < errormodel::kNumErrorChannels; ++e) {
    FiniteNumbers(JsonObject(chans, errormodel::ErrorChannelName(e), wc),
                  {"s", "l", "s_held", "l_held", "eps", "s_q", "R", "lambda", "alpha", "offset"},
                  JsonFieldName(wc, errormodel::ErrorChannelName(e)));
  }
  JsonMatrix(o, "channel_basis", 6, 6, w);
  FiniteNumbers(o, {"basis_rotation"}, w);
  Numbers(o, "ctrl_shrink", 3, w);
}
}  // namespace

void CheckFunnelJson(const json& j, const std::string& src, bool allow_infeasible) {
  if (!j.is_object()) {
    throw InputError(JsonFieldName(src, "format") + ": missing (the file is " + (j.is_array() ? "an array" : "a " +
                     std::string(j.type_name())) + ", not an object)");
  }
  RequireFormat(j, "rcvs.funnel/3", src);
  const bool converged = JsonBool(j, "converged", src);
  Strings(j, {"message", "error_model"}, src);
  if (j.contains("uniform_s")) JsonNumber(j, "uniform_s", src);
  if (j.contains("uniform_l")) JsonNumber(j, "uniform_l", src);
  const json& nodes = JsonArray(j, "nodes", src);
  if (allow_infeasible && !converged && nodes.empty()) return;
  FiniteNumbers(j, {"safe_set_radius", "mu", "lambda_V", "k_bar", "eps_setting", "terminal_pointing_deg",
                    "control_period_s", "offset_budget", "error_margin", "entry_fraction"}, src);
  (void)ParseEnum<Formulation>(JsonString(j, "formulation", src), JsonFieldName(src, "formulation"));
  if (j.contains("entry_max_log_det_Q0_scaled")) JsonNumber(j, "entry_max_log_det_Q0_scaled", src);
  Records(j, "kappa_history", src, false, CheckHistory);
  Records(j, "mu_search", src, true, [](const json& m, const std::string& w) {
    JsonNumber(m, "mu", w);
    JsonString(m, "status", w);
    NumberOrNull(m, "log_det_Q0_scaled", w);
  });
  Records(j, "channel_search", src, false, [](const json& c, const std::string& w) {
    Strings(c, {"channel", "gain_schedule", "message"}, w);
    JsonBool(c, "converged", w);
    NumbersOrNull(c, {"terminal_pointing_bound_deg", "log_det_Q0_scaled", "seconds"}, w);
  });
  {
    const json& solver = JsonObject(j, "solver", src);
    const std::string w = JsonFieldName(src, "solver");
    Strings(solver, {"name", "status", "phase"}, w);
    JsonInteger(solver, "iterations", w);
    NumbersOrNull(solver, {"solve_time_s", "gap", "max_violation", "total_seconds"}, w);
  }
  Strings(j, {"coordinates", "nonlinearity_channel"}, src);
  if (j.contains("gain_schedule")) JsonString(j, "gain_schedule", src);
  if (j.contains("design")) {  // absent in files written before the design search (docs/funnel.md § Design search)
    const json& d = JsonObject(j, "design", src);
    const std::string w = JsonFieldName(src, "design");
    Strings(d, {"mode", "verdict"}, w);
    JsonBool(d, "searched", w);
    JsonInteger(d, "max_syntheses", w);
    for (const char* key : {"ranges", "chosen"}) {
      const json& o = JsonObject(d, key, w);
      for (const auto& [k, v] : o.items()) {
        if (std::string(key) == "ranges") {
          Numbers(o, k, 2, JsonFieldName(w, key));
        } else {
          JsonNumber(o, k, JsonFieldName(w, key));
        }
      }
    }
    Records(d, "attempts", w, false, [](const json& a, const std::string& wa) {
      Strings(a, {"gain_schedule", "binding", "message"}, wa);
      JsonBool(a, "converged", wa);
      JsonBool(a, "torque_bound", wa);
      FiniteNumbers(a, {"bandwidth_fraction", "tracking_bandwidth_rad_s", "tracking_roll_bandwidth_rad_s", "log_det_Q0",
                        "seconds"}, wa);
      NumbersOrNull(a, {"torque_needed_Nm", "terminal_bound_deg"}, wa);
    });
  }
  JsonMatrix(j, "inertia", 3, 3, src);
  Numbers(j, "scaling", 6, src);
  Numbers(j, "control_scaling", 3, src);
  JsonMatrix(j, "C_mu", 6, 6, src);
  for (const char* key : {"E", "F", "G", "G_tilde"}) AnyMatrix(j, key, src);
  CheckNominalTable(j, src);
  const bool fixed_gain = j.contains("gain_schedule") && j["gain_schedule"] == std::string(EnumName(GainSource::kTracking));
  for (size_t k = 0; k < nodes.size(); ++k) {
    const std::string w = At(src, "nodes", k);
    if (!nodes[k].is_object()) throw InputError(w + ": not an object");
    CheckNode(nodes[k], w, fixed_gain);
  }
}

json FunnelFailureToJson(const std::string& message, const std::string& error_model, double uniform_s, double uniform_l) {
  return {{"format", "rcvs.funnel/3"}, {"converged", false},     {"message", message},
          {"error_model", error_model}, {"uniform_s", uniform_s}, {"uniform_l", uniform_l},
          {"nodes", json::array()}};
}

FunnelCertificate ReadFunnelCertificate(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                        const errormodel::ErrorProfile& errors, const std::filesystem::path& path) {
  return FunnelCertificateFromJson(scenario, nominal, errors, ReadJsonFile(path, "synthesize"), path.string());
}

FunnelCertificate FunnelCertificateFromJson(const Scenario& scenario, const guidance::NominalTrajectory& nominal,
                                            const errormodel::ErrorProfile& errors, json file, const std::string& src) {
  FunnelCertificate c;
  c.file = std::move(file);
  CheckFunnelJson(c.file, src);
  const NonlinearityChannel channel = FunnelChannelFromJson(c.file, src);
  const GainSource gain = FunnelGainFromJson(c.file, src);
  // The problem of the design the file was synthesised for (docs/funnel.md § Design search).
  c.problem = std::make_shared<FunnelProblem>(ScenarioOfDesign(scenario, c.file, src), nominal, errors, channel, gain);
  c.solution = FunnelSolutionFromJson(*c.problem, c.file, src);
  c.bounds = FunnelBoundsFromJson(*c.problem, c.file, src);
  return c;
}

NonlinearityChannel FunnelChannelFromJson(const json& j, const std::string& src) {
  if (!j.is_object() || !j.contains("nonlinearity_channel") || !j["nonlinearity_channel"].is_string()) {
    throw InputError(src + ": nonlinearity_channel: missing (a funnel.json of an older version: run `rcvs synthesize`)");
  }
  return ParseEnum<NonlinearityChannel>(j["nonlinearity_channel"].get<std::string>(), src + ": nonlinearity_channel");
}

GainSource FunnelGainFromJson(const json& j, const std::string& src) {
  if (j.is_object() && j.contains("gain_schedule") && !j["gain_schedule"].is_string()) {
    throw InputError(src + ": gain_schedule: must be a string");
  }
  return ParseEnum<GainSource>(j.value("gain_schedule", "lmi"), src + ": gain_schedule");
}

QProblemSolution FunnelSolutionFromJson(const FunnelProblem& p, const json& j, const std::string& src) {
  RequireFormat(j, "rcvs.funnel/3", src);
  if (FunnelChannelFromJson(j, src) != p.channel()) {
    throw InputError(src + ": nonlinearity_channel is \"" + j["nonlinearity_channel"].get<std::string>() +
                     "\", the problem reading it uses \"" + std::string(EnumName(p.channel())) + "\"");
  }
  if (FunnelGainFromJson(j, src) != p.gain_schedule()) {
    throw InputError(src + ": gain_schedule is \"" + j.value("gain_schedule", "lmi") + "\", the problem reading it uses \"" +
                     std::string(EnumName(p.gain_schedule())) + "\"");
  }
  const json& nodes = Nodes(p, j, src);
  const int n = p.num_nodes();
  QProblemSolution sol;
  const Mat6 D = p.D();
  const Mat3 Du = p.Du();
  sol.constants.lambda_V = JsonNumber(j, "lambda_V", src);
  sol.constants.eps_setting = JsonNumber(j, "eps_setting", src);
  sol.constants.mu = JsonNumber(j, "mu", src);
  sol.constants.formulation = ParseEnum<Formulation>(JsonString(j, "formulation", src), JsonFieldName(src, "formulation"));
  sol.constants.offset_budget = JsonNumber(j, "offset_budget", src);
  sol.constants.error_scale = JsonNumber(j, "error_margin", src);
  sol.constants.k_bar = JsonNumber(j, "k_bar", src);
  sol.constants.C_mu = JsonMatrix(j, "C_mu", 6, 6, src);
  // A file without the input channel was proved without [uncertainty].
  sol.constants.input_gain = j.contains("input_gain") ? JsonNumber(j, "input_gain", src) : 0.0;
  for (int k = 0; k < n; ++k) {
    const auto& o = nodes[k];
    const std::string w = src + ": nodes[" + std::to_string(k) + "]";
    const Mat6 Q = JsonMatrix(o, "Q", 6, 6, w);
    const MatX Y = JsonMatrix(o, "Y", 3, 6, w);
    sol.Q.push_back(D * Q * D);
    sol.Y.push_back(Du * Y * D);
    sol.K.push_back(sol.Y.back() * sol.Q.back().inverse());
    sol.constants.q_lo.push_back(JsonNumber(o, "q_lo", w));
    sol.constants.nu.push_back(JsonNumber(o, "nu", w));
    sol.constants.beta.push_back(JsonNumber(o, "beta", w));
    if (k + 1 < n) {
      sol.gamma.push_back(JsonNumber(o, "gamma", w));
      sol.multipliers.push_back({JsonNumber(o, "tau", w), JsonNumber(o, "tau_e", w), JsonNumber(o, "alpha", w), JsonNumber(o, "lambda", w)});
      sol.multipliers.back().offset = JsonNumber(o, "offset", w);
      sol.multipliers.back().defect = JsonNumber(o, "defect_multiplier", w);
      // A file without them was proved with the input channel's parts on the remainder's τ̃
      // (the same matrices with τ̃_u = τ̃_w = τ̃).
      sol.multipliers.back().tau_input = o.contains("tau_input") ? JsonNumber(o, "tau_input", w) : sol.multipliers.back().tau;
      sol.multipliers.back().tau_input_error =
          o.contains("tau_input_error") ? JsonNumber(o, "tau_input_error", w) : sol.multipliers.back().tau;
      sol.constants.defect.push_back(JsonNumber(o, "defect_bound", w));
      sol.constants.input_error_slope.push_back(o.contains("input_error_slope") ? JsonNumber(o, "input_error_slope", w) : 0.0);
      sol.constants.s_q.push_back(JsonNumber(o, "s_q", w));
      sol.constants.R.push_back(JsonNumber(o, "R", w));
      sol.constants.eps.push_back(JsonNumber(o, "eps", w));
      sol.constants.beta_interval.push_back(JsonNumber(o, "beta_interval", w));
      {
        const json& ho = JsonMember(o, "hold", w);
        const std::string wh = w + ".hold";
        SampledDataBound hb;
        hb.h = JsonNumber(ho, "h", wh);
        hb.a_sigma = JsonNumber(ho, "a_sigma", wh);
        hb.a_omega = JsonNumber(ho, "a_omega", wh);
        hb.g_sigma = JsonNumber(ho, "g_sigma", wh);
        hb.g_omega = JsonNumber(ho, "g_omega", wh);
        hb.a_cl = JsonNumber(ho, "a_cl", wh);
        hb.p = JsonNumber(ho, "p", wh);
        hb.q = JsonNumber(ho, "q", wh);
        hb.b = JsonNumber(ho, "b", wh);
        hb.c0 = JsonNumber(ho, "c0", wh);
        hb.defect = JsonNumber(ho, "defect", wh);
        hb.phi = JsonNumber(ho, "phi", wh);
        hb.c1 = JsonNumber(ho, "c1", wh);
        hb.p_sigma = JsonNumber(ho, "p_sigma", wh);
        hb.q_sigma = JsonNumber(ho, "q_sigma", wh);
        hb.p_omega = JsonNumber(ho, "p_omega", wh);
        hb.q_omega = JsonNumber(ho, "q_omega", wh);
        hb.s = JsonNumber(ho, "s", wh);
        hb.l = JsonNumber(ho, "l", wh);
        sol.constants.held.push_back(hb);
      }
      if (p.fixed_gain()) {
        std::array<double, 3> ec{}, sq{}, rc{};
        const json& chans = JsonMember(o, "error_channels", w);
        for (int e = 0; e < errormodel::kNumErrorChannels; ++e) {
          const std::string wc = w + ".error_channels";
          const json& ch = JsonMember(chans, errormodel::ErrorChannelName(e), wc);
          const std::string we = wc + "." + errormodel::ErrorChannelName(e);
          sol.constants.held.back().s_c[e] = JsonNumber(ch, "s_held", we);
          sol.constants.held.back().l_c[e] = JsonNumber(ch, "l_held", we);
          ec[e] = JsonNumber(ch, "eps", we);
          sq[e] = JsonNumber(ch, "s_q", we);
          rc[e] = JsonNumber(ch, "R", we);
          sol.multipliers.back().lambda_c[e] = JsonNumber(ch, "lambda", we);
          sol.multipliers.back().alpha_c[e] = JsonNumber(ch, "alpha", we);
          sol.multipliers.back().offset_c[e] = JsonNumber(ch, "offset", we);
        }
        const std::vector<double> shrink = JsonNumbers(o, "ctrl_shrink", w);
        if (shrink.size() != 3) throw InputError(JsonFieldName(w, "ctrl_shrink") + ": expected 3 numbers (one per torque axis)");
        sol.constants.ctrl_shrink.push_back(Vec3(shrink[0], shrink[1], shrink[2]));
        sol.constants.eps_c.push_back(ec);
        sol.constants.s_qc.push_back(sq);
        sol.constants.R_c.push_back(rc);
      }
    }
  }
  sol.log_det_Q0 = std::log(sol.Q[0].determinant());
  sol.result.status = sdp::SolveStatus::kSolved;
  sol.message = "read from " + src;
  return sol;
}

FunnelBounds FunnelBoundsFromJson(const FunnelProblem& p, const json& j, const std::string& src) {
  const json& nodes = Nodes(p, j, src);
  FunnelBounds b;
  const Mat6 D = p.D();
  const Mat3 Du = p.Du();
  for (int k = 0; k < p.num_nodes(); ++k) {
    const std::string w = src + ": nodes[" + std::to_string(k) + "]";
    b.bound.push_back(D * JsonMatrix(nodes[k], "Q_bound", 6, 6, w) * D);
    b.Q_max.push_back(D * JsonMatrix(nodes[k], "Q_max", 6, 6, w) * D);
    b.R_max.push_back(Du * JsonMatrix(nodes[k], "R_max", 3, 3, w) * Du);
  }
  return b;
}

namespace {
// o["status"], a solver status as sdp::to_string writes it.
sdp::SolveStatus SolveStatusField(const json& o, const std::string& where) {
  const std::string name = JsonString(o, "status", where);
  if (const auto s = sdp::SolveStatusFromName(name)) return *s;
  throw InputError(JsonFieldName(where, "status") + ": '" + name +
                   "' is not a solver status (kSolved, kSolvedInaccurate, kInfeasible, kDualInfeasible, "
                   "kIterationLimit, kNumericalError, kNotRun)");
}

// Files written before kappa_history carried the typed μ: the γ-iteration tries the μ candidates
// whose first Q-problem has a solution in decreasing order of its log det Q0 (RunGammaIteration),
// each opening with an iteration-0 record, so the k-th such record belongs to the k-th of them.
void AssignCandidateMu(const json& mu_search, const std::string& src, std::vector<IterationRecord>* history) {
  std::vector<std::pair<double, double>> solved;  // (log det Q0, μ)
  for (size_t i = 0; i < mu_search.size(); ++i) {
    const std::string w = src + ": mu_search[" + std::to_string(i) + "]";
    if (sdp::HasSolution(SolveStatusField(mu_search[i], w))) {
      solved.emplace_back(JsonNumber(mu_search[i], "log_det_Q0_scaled", w), JsonNumber(mu_search[i], "mu", w));
    }
  }
  std::stable_sort(solved.begin(), solved.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  size_t next = 0;
  for (IterationRecord& r : *history) {
    if (r.iteration == 0 && next < solved.size()) r.mu = solved[next++].second;
  }
}
}  // namespace

double FunnelRecord::EntryVolume() const { return std::pow(std::max(Q.at(0).determinant(), 0.0), 1.0 / 6.0); }

FunnelRecord FunnelRecordFromJson(const json& j, const std::string& src, bool allow_infeasible) {
  CheckFunnelJson(j, src, allow_infeasible);
  FunnelRecord f;
  f.path = src;
  f.converged = JsonBool(j, "converged", src);
  const json& message = JsonMember(j, "message", src);
  f.message = message.is_string() ? message.get<std::string>() : "";
  const json& error_model = JsonMember(j, "error_model", src);
  f.error_model = error_model.is_string() ? error_model.get<std::string>() : "";
  if (j.contains("uniform_s")) f.uniform_s = JsonNumber(j, "uniform_s", src);
  if (j.contains("uniform_l")) f.uniform_l = JsonNumber(j, "uniform_l", src);
  const json& nodes = JsonArray(j, "nodes", src);
  if (allow_infeasible && !f.converged && nodes.empty()) return f;
  if (j.contains("design")) {  // type-checked by CheckFunnelJson
    const json& d = j["design"];
    for (const auto& [k, v] : d["chosen"].items()) f.design_chosen.emplace_back(k, v.get<double>());
    f.design_verdict = d["verdict"].get<std::string>();
    f.design_syntheses = static_cast<int>(d["attempts"].size());
  }
  f.safe_set_radius = JsonNumber(j, "safe_set_radius", src);
  f.mu = JsonNumber(j, "mu", src);
  f.formulation = ParseEnum<Formulation>(JsonString(j, "formulation", src), JsonFieldName(src, "formulation"));
  f.offset_budget = JsonNumber(j, "offset_budget", src);
  f.error_margin = JsonNumber(j, "error_margin", src);
  if (j.contains("bound_margins")) f.bound_margins = BoundMarginsFromJson(j["bound_margins"], src + ": bound_margins");
  f.lambda_V = JsonNumber(j, "lambda_V", src);
  f.k_bar = JsonNumber(j, "k_bar", src);
  const json& history = JsonArray(j, "kappa_history", src);
  for (size_t i = 0; i < history.size(); ++i) {
    const std::string w = src + ": kappa_history[" + std::to_string(i) + "]";
    const json& h = history[i];
    IterationRecord r;
    r.iteration = static_cast<int>(JsonInteger(h, "iteration", w));
    r.kappa = JsonNumber(h, "kappa", w);
    r.kappa_original = JsonNumber(h, "kappa_original", w);
    r.gamma_max = JsonNumber(h, "gamma_max", w);
    if (h.contains("status")) r.status = SolveStatusField(h, w);
    if (h.contains("note")) r.note = JsonString(h, "note", w);
    if (h.contains("mu")) r.mu = JsonNumber(h, "mu", w);  // files before the typed μ: not recorded
    f.history.push_back(std::move(r));
  }
  if (j.contains("mu_search") && std::none_of(f.history.begin(), f.history.end(), [](const IterationRecord& r) {
        return std::isfinite(r.mu);
      })) {
    AssignCandidateMu(JsonArray(j, "mu_search", src), src, &f.history);
  }
  f.solver = JsonMember(j, "solver", src);
  f.gain_schedule = FunnelGainFromJson(j, src);
  if (nodes.size() < 2) throw InputError(JsonFieldName(src, "nodes") + ": expected at least two nodes");
  for (size_t k = 0; k < nodes.size(); ++k) {
    const std::string w = src + ": nodes[" + std::to_string(k) + "]";
    const json& n = nodes[k];
    f.t.push_back(JsonNumber(n, "t", w));
    if (k > 0 && !(f.t[k] > f.t[k - 1])) throw InputError(w + ".t: node times must increase");
    f.Q.push_back(JsonMatrix(n, "Q", 6, 6, w));
    f.Q_max.push_back(JsonMatrix(n, "Q_max", 6, 6, w));
    f.Y.push_back(JsonMatrix(n, "Y", 3, 6, w));
    f.K.push_back(JsonMatrix(n, "K", 3, 6, w));
    f.R_max.push_back(JsonMatrix(n, "R_max", 3, 3, w));
    f.s.push_back(JsonNumber(n, "s", w));
    f.l.push_back(JsonNumber(n, "l", w));
    f.gamma.push_back(JsonNumber(n, "gamma", w));
    if (Eigen::LLT<Mat6>(f.Q.back()).info() != Eigen::Success) throw InputError(w + ".Q: not positive definite");
  }
  return f;
}

FunnelRecord ReadFunnelRecord(const std::filesystem::path& path, bool allow_infeasible) {
  return FunnelRecordFromJson(ReadJsonFile(path, "synthesize"), path.string(), allow_infeasible);
}

GainsRecord ReadGainsRecord(const std::filesystem::path& path) {
  const std::string src = path.string();
  const json j = ReadJsonFile(path, "synthesize");
  if (!j.is_object()) throw InputError(JsonFieldName(src, "format") + ": missing (the file is not a JSON object)");
  RequireFormat(j, "rcvs.gains/1", src);
  GainsRecord g;
  g.format = JsonString(j, "format", src);
  Strings(j, {"law", "between_frames"}, src);
  (void)ParseEnum<GainSource>(JsonString(j, "gain_schedule", src), JsonFieldName(src, "gain_schedule"));
  JsonNumber(j, "control_period_s", src);
  JsonMatrix(j, "B", 6, 3, src);
  Numbers(j, "scaling", 6, src);
  Numbers(j, "control_scaling", 3, src);
  Records(j, "nodes", src, false, [](const json& n, const std::string& w) {
    JsonNumber(n, "t", w);
    Numbers(n, "x_nom", 6, w);
    Numbers(n, "u_nom", 3, w);
    JsonMatrix(n, "K", 3, 6, w);
    JsonMatrix(n, "Q", 6, 6, w);
    JsonMatrix(n, "Y", 3, 6, w);
    JsonMatrix(n, "A", 6, 6, w);
  });
  g.num_nodes = static_cast<int>(j["nodes"].size());
  return g;
}

}  // namespace rcvs::funnel
