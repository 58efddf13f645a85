// The certificate and the controller from Python: rcvs.Funnel (funnel.json read by the library's
// ReadFunnelCertificate into the FunnelProblem of its run, evaluated with the same QAt/YAt
// first-order hold and nominal interpolation as verification, docs/funnel.md), rcvs.GainSchedule
// (the dependency-free evaluator include/rcvs/gain_schedule.h itself, docs/export.md) and
// rcvs.propagate (the attitude dynamics of Eq. 57 over one held command, as verification's
// closed loop integrates them).
#include <cmath>
#include <filesystem>
#include <memory>

#include <Eigen/Cholesky>
#include <pybind11/stl.h>

#include "bindings.h"
#include "core/error.h"
#include "core/io.h"
#include "core/json_io.h"
#include "dynamics/attitude.h"
#include "dynamics/integrator.h"
#include "funnel/certificate.h"
#include "funnel/problem.h"
#include "funnel/qproblem.h"
#include "pipeline/pipeline.h"
#include "rcvs/gain_schedule.h"

namespace rcvs::python {

namespace {

namespace fs = std::filesystem;

class Funnel {
 public:
  Funnel(const std::string& path, const Scenario& scenario) : path_(path) {
    RunContext ctx;
    ctx.scenario = scenario;
    ctx.out_dir = fs::path(path).parent_path().empty() ? fs::path(".") : fs::path(path).parent_path();
    nlohmann::json file = ReadJsonFile(path, "synthesize");
    // The run's nominal and error profile, as verification builds the problem.
    const guidance::NominalTrajectory nominal = pipeline::LoadNominal(ctx);
    funnel::FunnelCertificate cert = funnel::FunnelCertificateFromJson(
        scenario, nominal, pipeline::LoadErrorProfile(ctx, nominal), std::move(file), path);
    json_ = std::move(cert.file);
    problem_ = std::move(cert.problem);
    sol_ = std::move(cert.solution);
    // Node times come from the scenario's [horizon]: a funnel loaded with another scenario would
    // be evaluated on the wrong time grid (the node count alone may agree).
    for (int k = 0; k < problem_->num_nodes(); ++k) {
      const double t_file = json_["nodes"][k]["t"].get<double>(), t_scenario = problem_->nodes()[k].t;
      if (std::abs(t_file - t_scenario) > 1e-9 * std::max(1.0, std::abs(t_scenario))) {
        throw InputError(path + ": nodes[" + std::to_string(k) + "].t = " + FormatFull(t_file) +
                         " s, but the scenario puts that node at " + FormatFull(t_scenario) +
                         " s (load the funnel with the scenario of its run)");
      }
    }
    scenario_ = scenario;
  }

  const Scenario& scenario() const { return scenario_; }
  const nlohmann::json& json() const { return json_; }
  double t0() const { return problem_->nodes().front().t; }
  double tf() const { return problem_->nodes().back().t; }

  std::vector<double> Times() const {
    std::vector<double> t;
    for (const auto& n : problem_->nodes()) t.push_back(n.t);
    return t;
  }

  // InputError unless t is inside the certified horizon (QAt would clamp silently).
  void CheckTime(double t) const {
    const double slack = 1e-9 * std::max(1.0, tf());
    if (!(t >= t0() - slack && t <= tf() + slack)) {
      throw InputError("t: " + FormatFull(t) + " s is outside the funnel's horizon [" + FormatFull(t0()) + ", " +
                       FormatFull(tf()) + "] s");
    }
  }

  /// Q(t) physical: D⁻¹ Q̃(t) D⁻¹ with Q̃ the first-order hold of the nodes.
  Mat6 Q(double t) const { return funnel::QToPhysical(*problem_, funnel::QAt(*problem_, sol_.Q, t)); }
  /// K(t) physical = D_u⁻¹ K̃(t) D, K̃ = GainAt (Ỹ(t) Q̃(t)⁻¹, or the fixed gain's FOH) as in
  /// verification's loop.
  MatX K(double t) const {
    const MatX K_scaled = funnel::GainAt(*problem_, sol_, t);
    return problem_->Du().inverse() * K_scaled * problem_->D();
  }
  Vec6 NominalState(double t) const { return problem_->nominal().State(t); }
  Vec3 NominalTorque(double t) const { return problem_->nominal().Torque(t); }

  /// V(t, x) = η̃ᵀ Q̃(t)⁻¹ η̃, η̃ = D (x − x̄(t)): the arithmetic of ClosedLoop::Observe
  /// (src/verify/closed_loop.cc), so membership V ≤ 1 agrees with verification's.
  double V(double t, const Vec6& x) const {
    const Vec6 eta_s = problem_->D() * (x - problem_->nominal().State(t));
    const Mat6 Qinv = funnel::QAt(*problem_, sol_.Q, t).inverse();
    return eta_s.dot(Qinv * eta_s);
  }

 private:
  std::string path_;
  Scenario scenario_;
  nlohmann::json json_;
  std::shared_ptr<funnel::FunnelProblem> problem_;
  funnel::QProblemSolution sol_;
};

// f(t) for every time, stacked: (rows, cols) per time, no leading axis for a scalar t.
template <class F>
py::array_t<double> MatricesAt(const Funnel& f, const py::object& t_obj, int rows, int cols, F&& fn) {
  const Times t = ToTimes(t_obj, "t");
  for (double ti : t.t) f.CheckTime(ti);
  std::vector<py::ssize_t> shape = {static_cast<py::ssize_t>(t.t.size()), rows};
  if (cols > 0) shape.push_back(cols);
  py::array_t<double> out = NewArray(shape, t.scalar);
  double* p = out.mutable_data();
  for (double ti : t.t) {
    const MatX m = fn(ti);
    for (int i = 0; i < rows; ++i)
      for (int j = 0; j < std::max(cols, 1); ++j) *p++ = m(i, j);
  }
  return out;
}

py::array_t<double> VArray(const Funnel& f, const py::object& t_obj, const py::object& x_obj, bool* scalar) {
  const Times t = ToTimes(t_obj, "t");
  const Rows x = ToRows(x_obj, 6, "x");
  const size_t n = Broadcast(t, x, "t", "x");
  for (double ti : t.t) f.CheckTime(ti);
  *scalar = t.scalar && x.scalar;
  py::array_t<double> out(static_cast<py::ssize_t>(n));
  double* p = out.mutable_data();
  for (size_t i = 0; i < n; ++i) {
    p[i] = f.V(t.scalar ? t.t[0] : t.t[i], Vec6(x.scalar ? x.rows[0] : x.rows[i]));
  }
  return out;
}

std::vector<int> CheckAxes(const std::vector<int>& axes) {
  if (axes.empty()) throw InputError("axes: give at least one state index (0-2: sigma_BN, 3-5: omega_BN_B)");
  for (size_t i = 0; i < axes.size(); ++i) {
    if (axes[i] < 0 || axes[i] > 5) {
      throw InputError("axes: " + std::to_string(axes[i]) + " is not a state index 0..5 (0-2: sigma_BN, 3-5: omega_BN_B)");
    }
    for (size_t j = 0; j < i; ++j)
      if (axes[j] == axes[i]) throw InputError("axes: index " + std::to_string(axes[i]) + " is repeated");
  }
  return axes;
}

// The controller of gains.csv + nominal.csv; the header's std::runtime_error (a file, a line, a
// non-positive-definite Q) is bad input here.
template <class F>
auto Guard(F&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (const InputError&) {
    throw;
  } catch (const std::runtime_error& e) {
    throw InputError(e.what());
  }
}

py::array_t<double> Control(const GainSchedule& g, const py::object& t_obj, const py::object& y_obj) {
  const Times t = ToTimes(t_obj, "t");
  const Rows y = ToRows(y_obj, 6, "y");
  const size_t n = Broadcast(t, y, "t", "y");
  py::array_t<double> out = NewArray({static_cast<py::ssize_t>(n), 3}, t.scalar && y.scalar);
  double* p = out.mutable_data();
  for (size_t i = 0; i < n; ++i) {
    const VecX& yi = y.scalar ? y.rows[0] : y.rows[i];
    const std::array<double, 6> ya = {yi[0], yi[1], yi[2], yi[3], yi[4], yi[5]};
    const auto u = Guard([&] { return g.Control(t.scalar ? t.t[0] : t.t[i], ya); });
    for (int r = 0; r < 3; ++r) *p++ = u[r];
  }
  return out;
}

}  // namespace

void RegisterFunnel(py::module_& m) {
  py::class_<Funnel, std::shared_ptr<Funnel>>(m, "Funnel", R"(A funnel certificate (funnel.json, docs/funnel.md) of one run.

The funnel is E(t) = {x : V(t, x) ≤ 1}, V = η̃ᵀ Q̃(t)⁻¹ η̃, η̃ = D (x − x̄(t)) — equivalently
ηᵀ Q(t)⁻¹ η with the physical Q — around the nominal x̄(t); Q, Y are first-order hold between
the nodes and the controller is u = ū(t) + K(t) y, K(t) = Y(t) Q(t)⁻¹ (for a fixed-gain funnel,
gain_schedule "tracking": the first-order hold of the nodes' K).  States are
x = [σ_BN (MRP, 3); ω_BN_B (rad/s, 3)], torques u_B in N·m, physical units throughout.

Every method taking t accepts a number or a 1-D array of times (results gain a leading axis);
times outside [t0, tf] raise rcvs.InputError.  Built from the library's own reader and the same
interpolation as `rcvs verify`, so contains() is verification's membership test.)")
      .def_static(
          "load",
          [](const std::string& path, const py::object& scenario) {
            return std::make_shared<Funnel>(path, ScenarioArg(scenario));
          },
          py::arg("path"), py::arg("scenario") = py::none(),
          "Reads RUN/funnel.json with RUN/nominal.csv (and RUN/error_model.json when the scenario uses it).  "
          "`scenario` is the run's scenario (a Scenario or a file path; None: the default one); rcvs.InputError if the file does not match it.")
      .def_property_readonly("times",
                             [](const Funnel& f) {
                               const std::vector<double> t = f.Times();
                               py::array_t<double> out(static_cast<py::ssize_t>(t.size()));
                               std::copy(t.begin(), t.end(), out.mutable_data());
                               return out;
                             },
                             "Node times [s] (the first-order-hold grid).")
      .def_property_readonly("t0", &Funnel::t0, "Start of the certified horizon [s].")
      .def_property_readonly("tf", &Funnel::tf, "End of the certified horizon [s].")
      .def_property_readonly("scenario", [](const Funnel& f) { return PyScenario{f.scenario()}; },
                             "The scenario the funnel was loaded with.")
      .def_property_readonly("converged", [](const Funnel& f) { return f.json().value("converged", false); },
                             "Whether the γ-iteration converged.")
      .def_property_readonly("data", [](const Funnel& f) { return JsonToPython(f.json()); },
                             "The whole of funnel.json as a dict (every field, including ones this class does not use).")
      .def(
          "Q", [](const Funnel& f, const py::object& t) { return MatricesAt(f, t, 6, 6, [&](double ti) { return MatX(f.Q(ti)); }); },
          py::arg("t"), "Q(t), physical (6×6; (N, 6, 6) for N times): the funnel's shape matrix.")
      .def(
          "K", [](const Funnel& f, const py::object& t) { return MatricesAt(f, t, 3, 6, [&](double ti) { return f.K(ti); }); },
          py::arg("t"), "The certified gain K(t) [N·m per unit of y]: Y(t) Q(t)⁻¹, or the FOH of the nodes' K of a "
                         "fixed-gain funnel (3×6; (N, 3, 6) for N times).")
      .def(
          "nominal",
          [](const Funnel& f, const py::object& t) {
            return py::make_tuple(MatricesAt(f, t, 6, 0, [&](double ti) { return MatX(f.NominalState(ti)); }),
                                  MatricesAt(f, t, 3, 0, [&](double ti) { return MatX(f.NominalTorque(ti)); }));
          },
          py::arg("t"),
          "(x̄(t), ū(t)): the nominal state [σ_BN; ω_BN_B] (6 or (N, 6)) and torque u_B [N·m] (3 or (N, 3)).")
      .def(
          "V",
          [](const Funnel& f, const py::object& t, const py::object& x) -> py::object {
            bool scalar = false;
            py::array_t<double> v = VArray(f, t, x, &scalar);
            if (scalar) return py::float_(v.at(0));
            return v;
          },
          py::arg("t"), py::arg("x"),
          "V(t, x) = η̃ᵀ Q̃(t)⁻¹ η̃ for states x (6 or (N, 6); one state per time, or one for all times).")
      .def(
          "contains",
          [](const Funnel& f, const py::object& t, const py::object& x, double tol) -> py::object {
            bool scalar = false;
            py::array_t<double> v = VArray(f, t, x, &scalar);
            py::array_t<bool> out(v.size());
            bool* o = out.mutable_data();
            const double* pv = v.data();
            for (py::ssize_t i = 0; i < v.size(); ++i) o[i] = pv[i] <= 1.0 + tol;  // NaN: outside
            if (scalar) return py::bool_(o[0]);
            return out;
          },
          py::arg("t"), py::arg("x"), py::arg("tol") = 0.0,
          "V(t, x) ≤ 1 + tol (bool, or a bool array).  `rcvs verify`'s Monte Carlo counts a state inside with "
          "tol = 1e-6.")
      .def(
          "project",
          [](const Funnel& f, const py::object& t, const std::vector<int>& axes_in) {
            const std::vector<int> axes = CheckAxes(axes_in);
            const int k = static_cast<int>(axes.size());
            auto center = MatricesAt(f, t, k, 0, [&](double ti) {
              const Vec6 x = f.NominalState(ti);
              MatX c(k, 1);
              for (int i = 0; i < k; ++i) c(i, 0) = x[axes[i]];
              return c;
            });
            // The shadow of {η : ηᵀ Q⁻¹ η ≤ 1} on a set of coordinates is the ellipsoid of Q's
            // principal submatrix on them (docs/python.md § Funnel.project).
            auto shape = MatricesAt(f, t, k, k, [&](double ti) {
              const Mat6 Q = f.Q(ti);
              MatX s(k, k);
              for (int i = 0; i < k; ++i)
                for (int j = 0; j < k; ++j) s(i, j) = Q(axes[i], axes[j]);
              return s;
            });
            return py::make_tuple(center, shape);
          },
          py::arg("t"), py::arg("axes"),
          "The projection of E(t) on the state components `axes` (e.g. [0, 1] for σ_1, σ_2; [3] for ω_1): "
          "(centre x̄(t)[axes], Q(t)[axes][:, axes]), i.e. {z : (z − c)ᵀ S⁻¹ (z − c) ≤ 1}.  For one axis the "
          "band is c ± √S.")
      .def(
          "ellipse",
          [](const Funnel& f, double t, const std::vector<int>& axes_in, int points) {
            const std::vector<int> axes = CheckAxes(axes_in);
            if (axes.size() != 2) throw InputError("axes: ellipse() needs exactly two state indices");
            if (points < 3) throw InputError("points: " + std::to_string(points) + " is fewer than 3");
            f.CheckTime(t);
            const Mat6 Q = f.Q(t);
            Eigen::Matrix2d S;
            S << Q(axes[0], axes[0]), Q(axes[0], axes[1]), Q(axes[1], axes[0]), Q(axes[1], axes[1]);
            const Eigen::Matrix2d L = Eigen::LLT<Eigen::Matrix2d>(S).matrixL();  // S = L Lᵀ: the unit circle's image
            const Vec6 x = f.NominalState(t);
            py::array_t<double> out({static_cast<py::ssize_t>(points), static_cast<py::ssize_t>(2)});
            double* p = out.mutable_data();
            for (int i = 0; i < points; ++i) {
              const double a = 2.0 * M_PI * i / (points - 1);
              const Eigen::Vector2d z = Eigen::Vector2d(x[axes[0]], x[axes[1]]) + L * Eigen::Vector2d(std::cos(a), std::sin(a));
              *p++ = z[0];
              *p++ = z[1];
            }
            return out;
          },
          py::arg("t"), py::arg("axes"), py::arg("points") = 100,
          "`points` points (closed: the last equals the first) on the boundary of project(t, axes) for two axes, "
          "shape (points, 2), for plotting.")
      .def("__repr__", [](const Funnel& f) {
        return "<rcvs.Funnel: " + std::to_string(f.Times().size()) + " nodes on [" + FormatFull(f.t0()) + ", " +
               FormatFull(f.tf()) + "] s>";
      });

  py::class_<GainSchedule>(m, "GainSchedule", R"(The exported controller (docs/export.md) evaluated by include/rcvs/gain_schedule.h:
u(t, y) = ū(t) + K(t) y, K(t) = Y(t) Q(t)⁻¹ with Q, Y first-order hold between the rows of
gains.csv (the FOH of its K columns when it has them: a fixed-gain funnel) and ū(t) linear between the rows of nominal.csv; y = [σ̂_BN − σ̄_BN; ω̂_BN_B − ω̄_BN_B],
u_B in N·m.  Times outside the schedule are clamped to its ends, as the header does.)")
      .def_static(
          "load",
          [](const std::string& gains_csv, const py::object& nominal_csv) {
            const std::string nominal = nominal_csv.is_none()
                                            ? (fs::path(gains_csv).parent_path() / "nominal.csv").string()
                                            : nominal_csv.cast<std::string>();
            return Guard([&] { return GainSchedule::Load(gains_csv, nominal); });
          },
          py::arg("gains_csv"), py::arg("nominal_csv") = py::none(),
          "Reads gains.csv and nominal.csv (default: the one beside gains.csv); rcvs.InputError naming the file "
          "and line.")
      .def_property_readonly("t0", &GainSchedule::t0, "First node time [s].")
      .def_property_readonly("tf", &GainSchedule::tf, "Last node time [s].")
      .def("control", &Control, py::arg("t"), py::arg("y"),
           "u(t, y) [N·m]: 3, or (N, 3) for N times and/or N rows of y (6 or (N, 6)).")
      .def(
          "gain",
          [](const GainSchedule& g, const py::object& t_obj) {
            const Times t = ToTimes(t_obj, "t");
            py::array_t<double> out = NewArray({static_cast<py::ssize_t>(t.t.size()), 3, 6}, t.scalar);
            double* p = out.mutable_data();
            for (double ti : t.t) {
              const auto K = Guard([&] { return g.Gain(ti); });
              p = std::copy(K.begin(), K.end(), p);
            }
            return out;
          },
          py::arg("t"), "K(t) (3×6, or (N, 3, 6)).")
      .def(
          "nominal_torque",
          [](const GainSchedule& g, const py::object& t_obj) {
            const Times t = ToTimes(t_obj, "t");
            py::array_t<double> out = NewArray({static_cast<py::ssize_t>(t.t.size()), 3}, t.scalar);
            double* p = out.mutable_data();
            for (double ti : t.t) {
              const auto u = g.NominalTorque(ti);
              p = std::copy(u.begin(), u.end(), p);
            }
            return out;
          },
          py::arg("t"), "ū(t) [N·m] (3, or (N, 3)).")
      .def(
          "predict",
          [](const GainSchedule& g, double t_k, const py::object& y_obj, const py::object& t_obj, double max_step_s) {
            const Rows y = ToRows(y_obj, 6, "y_k");
            if (!y.scalar) throw InputError("y_k: one frame's y (6 values) is expected");
            const std::array<double, 6> yk = {y.rows[0][0], y.rows[0][1], y.rows[0][2], y.rows[0][3], y.rows[0][4], y.rows[0][5]};
            const Times t = ToTimes(t_obj, "t");
            py::array_t<double> out = NewArray({static_cast<py::ssize_t>(t.t.size()), 6}, t.scalar);
            double* p = out.mutable_data();
            for (double ti : t.t) {
              const auto yt = Guard([&] { return g.Predict(t_k, yk, ti, max_step_s); });
              p = std::copy(yt.begin(), yt.end(), p);
            }
            return out;
          },
          py::arg("t_k"), py::arg("y_k"), py::arg("t"), py::arg("max_step_s") = 0.01,
          "y(t) between camera frames (docs/theory.md § Sampled-data feedback): the frame's y_k at t_k "
          "propagated by dy/dt = (A(t) + B K(t)) y to t ≥ t_k (6, or (N, 6)); the certified law applies "
          "control(t, predict(t_k, y_k, t)) until the next frame.");

  m.def(
      "propagate",
      [](const PyScenario& s, const py::object& x_obj, const py::object& u_obj, double dt) {
        const Rows x = ToRows(x_obj, 6, "x"), u = ToRows(u_obj, 3, "u");
        if (!x.scalar || !u.scalar) throw InputError("x, u: propagate takes one state (6,) and one torque (3,)");
        if (!(dt > 0.0) || !std::isfinite(dt)) throw InputError("dt: " + FormatFull(dt) + " s must be > 0");
        const dynamics::RigidBody body(s.scenario.ego.inertia_kg_m2);
        const Vec3 u_B = u.rows[0];
        auto f = [&](double, const Vec6& xx) { return body.AttitudeRhs(xx, u_B); };
        // Equal RK4 steps of at most horizon.integration_step_s and at least two per held command,
        // as verification's closed loop integrates a control period (src/verify/closed_loop.cc).
        const double steps = std::max(2.0, std::ceil(dt / s.scenario.horizon.integration_step_s - 1e-9));
        const double h = dt / steps;
        const Vec6 x1 = dynamics::IntegrateRk4(f, 0.0, Vec6(x.rows[0]), dt, h);
        py::array_t<double> out(6);
        std::copy(x1.data(), x1.data() + 6, out.mutable_data());
        return out;
      },
      py::arg("scenario"), py::arg("x"), py::arg("u"), py::arg("dt"),
      "The attitude state x = [σ_BN; ω_BN_B] after dt seconds under the constant torque u_B [N·m] (Eq. 57: "
      "σ̇ = ¼[B(σ)]ω, Jω̇ = (Jω)×ω + u with the scenario's ego inertia; RK4), for simulating a zero-order-hold "
      "closed loop.");
}

}  // namespace rcvs::python
