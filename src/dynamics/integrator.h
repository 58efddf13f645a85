// ODE integrators used by everything downstream: classical Runge–Kutta 4 with a fixed step and
// the adaptive Dormand–Prince 5(4) pair (Hairer, Nørsett & Wanner, Solving ODEs I, Table 5.2).
// The state is any Eigen column vector; f(t, x) returns ẋ.  `post` is applied to the state after
// every accepted step (e.g. MRP shadow-set switching, which changes the representation, not the
// attitude).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/error.h"

namespace rcvs::dynamics {

struct NoPostStep {
  template <class X>
  void operator()(X&) const {}
};

/// One classical RK4 step of size h.
template <class X, class F>
X Rk4Step(const F& f, double t, const X& x, double h) {
  const X k1 = f(t, x);
  const X k2 = f(t + 0.5 * h, X(x + (0.5 * h) * k1));
  const X k3 = f(t + 0.5 * h, X(x + (0.5 * h) * k2));
  const X k4 = f(t + h, X(x + h * k3));
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

/// Integrates from t0 to tf with steps of h (the last one shortened to land on tf).
template <class X, class F, class Post = NoPostStep>
X IntegrateRk4(const F& f, double t0, X x, double tf, double h, Post post = {}) {
  if (!(h > 0.0)) throw std::invalid_argument("IntegrateRk4: step h must be > 0");
  const long n = static_cast<long>(std::ceil((tf - t0) / h - 1e-9));
  for (long i = 0; i < n; ++i) {
    const double t = t0 + static_cast<double>(i) * h;
    const double step = std::min(h, tf - t);
    x = Rk4Step(f, t, x, step);
    post(x);
  }
  return x;
}

struct DopriOptions {
  double rtol = 1e-10;          ///< [-] relative tolerance per component
  double atol = 1e-12;          ///< [state units] absolute tolerance per component
  double initial_step = 0.0;    ///< [s] 0: chosen from the tolerances
  double max_step = std::numeric_limits<double>::infinity();  ///< [s]
  long max_steps = 10'000'000;  ///< accepted + rejected steps before giving up
};

struct DopriStats {
  long accepted = 0;
  long rejected = 0;
  long evaluations = 0;
};

/// Adaptive Dormand–Prince 5(4) with local extrapolation (FSAL).  Throws RunError if the step
/// size underflows or max_steps is exceeded.
template <class X, class F, class Post = NoPostStep>
X IntegrateDopri(const F& f, double t0, X x, double tf, const DopriOptions& opt = {}, DopriStats* stats = nullptr,
                 Post post = {}) {
  constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
  constexpr double a21 = 1.0 / 5;
  constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
  constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
  constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
  constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                   a65 = -5103.0 / 18656;
  constexpr double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784, b6 = 11.0 / 84;
  // e = b − b̂ (5th minus 4th order weights)
  constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                   e6 = 22.0 / 525, e7 = -1.0 / 40;
  DopriStats local;
  DopriStats& st = stats ? *stats : local;
  const double span = tf - t0;
  if (span == 0.0) return x;
  if (!(span > 0.0)) throw std::invalid_argument("IntegrateDopri: tf must be >= t0");
  auto err_norm = [&](const X& err, const X& x0, const X& x1) {
    const auto scale = opt.atol + opt.rtol * x0.array().abs().max(x1.array().abs());
    return std::sqrt((err.array() / scale).square().mean());
  };
  double t = t0;
  X k1 = f(t, x);
  ++st.evaluations;
  double h = opt.initial_step;
  if (!(h > 0.0)) {
    const double d0 = err_norm(x, x, x), d1 = err_norm(k1, x, x);
    h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 * span : 0.01 * d0 / d1;
  }
  h = std::min({h, opt.max_step, span});
  while (t < tf) {
    if (st.accepted + st.rejected >= opt.max_steps) {
      throw RunError("IntegrateDopri: more than " + std::to_string(opt.max_steps) + " steps (stiff or tolerances too tight)");
    }
    if (t + h > tf) h = tf - t;
    const X k2 = f(t + c2 * h, X(x + h * (a21 * k1)));
    const X k3 = f(t + c3 * h, X(x + h * (a31 * k1 + a32 * k2)));
    const X k4 = f(t + c4 * h, X(x + h * (a41 * k1 + a42 * k2 + a43 * k3)));
    const X k5 = f(t + c5 * h, X(x + h * (a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4)));
    const X k6 = f(t + h, X(x + h * (a61 * k1 + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5)));
    const X x_new = x + h * (b1 * k1 + b3 * k3 + b4 * k4 + b5 * k5 + b6 * k6);
    const X k7 = f(t + h, x_new);
    st.evaluations += 6;
    const X err = h * (e1 * k1 + e3 * k3 + e4 * k4 + e5 * k5 + e6 * k6 + e7 * k7);
    const double en = err_norm(err, x, x_new);
    const double factor = en > 0.0 ? std::clamp(0.9 * std::pow(en, -0.2), 0.2, 5.0) : 5.0;
    if (en <= 1.0) {
      t = (tf - (t + h) < 1e-14 * std::abs(tf)) ? tf : t + h;
      x = x_new;
      post(x);
      ++st.accepted;
      if (x == x_new) {
        k1 = k7;  // first same as last
      } else {
        k1 = f(t, x);  // a post-step change of representation invalidates the FSAL derivative
        ++st.evaluations;
      }
      h = std::min(h * factor, opt.max_step);
    } else {
      ++st.rejected;
      h *= std::max(factor, 0.1);
    }
    if (h < 1e-14 * std::max(1.0, std::abs(t))) throw RunError("IntegrateDopri: step size underflow at t = " + std::to_string(t));
  }
  return x;
}

}  // namespace rcvs::dynamics
