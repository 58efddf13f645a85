#!/usr/bin/python3
"""Fig. 7a from Python: the funnel of a run and a fresh closed-loop simulation (docs/python.md).

    PYTHONPATH=build/release/python /usr/bin/python3 examples/python/funnel_plot.py runs/default \\
        [--scenario FILE] [--out funnel_plot.png] [--runs 3] [--seed 1]

Loads RUN/funnel.json and the exported controller RUN/gains.csv, draws for every state component
the band x̄_i(t) ± √Q_ii(t) (the projection of the funnel on that component, Fig. 7a), then
simulates `--runs` closed loops u = ū(t) + K(t) y, y = x − x̄(t), held at the verification's
control rate on the nonlinear attitude dynamics (rcvs.propagate), each started on the boundary
of the funnel at t = 0, and overlays them, with V(t) and the (σ_1, σ_2) ellipses at three times.
Writes a PNG (matplotlib, Agg backend).
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)
import numpy as np  # noqa: E402

import rcvs  # noqa: E402

STATE_LABELS = ["σ_BN,1", "σ_BN,2", "σ_BN,3", "ω_BN_B,1 [rad/s]", "ω_BN_B,2 [rad/s]", "ω_BN_B,3 [rad/s]"]


def simulate(funnel, gains, x0, rate_hz):
    """One zero-order-hold closed loop from x0 over the funnel's horizon: times, states, torques."""
    dt = 1.0 / rate_hz
    steps = int(round((funnel.tf - funnel.t0) / dt))
    t = funnel.t0 + dt * np.arange(steps + 1)
    x = np.empty((steps + 1, 6))
    u = np.empty((steps, 3))
    x[0] = x0
    for k in range(steps):
        u[k] = gains.control(t[k], x[k] - funnel.nominal(t[k])[0])
        x[k + 1] = rcvs.propagate(funnel.scenario, x[k], u[k], dt)
    return t, x, u


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run_dir", help="a run directory with funnel.json, gains.csv and nominal.csv")
    p.add_argument("--scenario", help="the run's scenario file (default: the built-in scenario)")
    p.add_argument("--out", default="funnel_plot.png", help="PNG to write")
    p.add_argument("--runs", type=int, default=3, help="closed-loop simulations to draw")
    p.add_argument("--seed", type=int, default=1, help="seed of their initial states")
    args = p.parse_args()

    scenario = rcvs.Scenario.load(args.scenario) if args.scenario else rcvs.Scenario.default()
    funnel = rcvs.Funnel.load(os.path.join(args.run_dir, "funnel.json"), scenario)
    gains = rcvs.GainSchedule.load(os.path.join(args.run_dir, "gains.csv"), os.path.join(args.run_dir, "nominal.csv"))

    t = np.linspace(funnel.t0, funnel.tf, 501)
    xbar, _ = funnel.nominal(t)
    Q = funnel.Q(t)
    half_width = np.sqrt(np.diagonal(Q, axis1=1, axis2=2))  # the band of each component: √Q_ii

    # Initial states on ∂E(t0): x̄(0) + L v, Q(0) = L Lᵀ, v a random unit vector.
    rng = np.random.default_rng(args.seed)
    L0 = np.linalg.cholesky(funnel.Q(funnel.t0))
    runs = []
    for _ in range(args.runs):
        v = rng.normal(size=6)
        x0 = funnel.nominal(funnel.t0)[0] + L0 @ (0.999 * v / np.linalg.norm(v))
        runs.append(simulate(funnel, gains, x0, scenario.verify.control_rate_hz))

    fig, axes = plt.subplots(3, 3, figsize=(13, 10), constrained_layout=True)
    for i in range(6):
        ax = axes.flat[i]
        ax.fill_between(t, xbar[:, i] - half_width[:, i], xbar[:, i] + half_width[:, i], color="tab:blue", alpha=0.25,
                        label="funnel x̄ ± √Q_ii")
        ax.plot(t, xbar[:, i], color="tab:blue", lw=1, label="nominal")
        for k, (tr, xr, _) in enumerate(runs):
            ax.plot(tr, xr[:, i], color="tab:red", lw=0.8, alpha=0.8, label="closed loop" if k == 0 else None)
        ax.set_title(STATE_LABELS[i])
        ax.set_xlabel("t [s]")
    axes.flat[0].legend(fontsize=7)

    ax = axes.flat[6]
    for tr, xr, _ in runs:
        ax.plot(tr, funnel.V(tr, xr), lw=0.8)
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_title("V(t, x(t)) (≤ 1 inside the funnel)")
    ax.set_xlabel("t [s]")

    ax = axes.flat[7]
    for tk, colour in zip([funnel.t0, 0.5 * (funnel.t0 + funnel.tf), funnel.tf], ["tab:green", "tab:orange", "tab:purple"]):
        ring = funnel.ellipse(tk, [0, 1])
        ax.plot(ring[:, 0], ring[:, 1], color=colour, label=f"t = {tk:g} s")
        for tr, xr, _ in runs:
            k = int(np.argmin(np.abs(tr - tk)))
            ax.plot(xr[k, 0], xr[k, 1], "o", color=colour, ms=3)
    ax.set_title("projection on (σ_1, σ_2) and the runs")
    ax.set_xlabel("σ_BN,1")
    ax.set_ylabel("σ_BN,2")
    ax.legend(fontsize=7)

    ax = axes.flat[8]
    for tr, _, ur in runs:
        ax.plot(tr[:-1], ur, lw=0.6)
    u_max = scenario.constraints.u_max_Nm
    ax.axhline(u_max, color="k", ls="--", lw=0.8)
    ax.axhline(-u_max, color="k", ls="--", lw=0.8)
    ax.set_title("torque u_B [N·m] of the runs")
    ax.set_xlabel("t [s]")

    fig.suptitle(f"Funnel of {args.run_dir} and {args.runs} closed-loop runs from its boundary")
    fig.savefig(args.out, dpi=90)
    worst = max(float(funnel.V(tr, xr).max()) for tr, xr, _ in runs)
    print(f"wrote {args.out}: {args.runs} runs, worst V {worst:.4f} ({'inside' if worst <= 1 else 'LEFT'} the funnel)")


if __name__ == "__main__":
    main()
