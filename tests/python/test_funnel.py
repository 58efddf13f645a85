"""rcvs.Funnel on the tiny run: against funnel.json itself, an independent numpy evaluation of
the funnel, and the V values `rcvs verify` recorded along its Monte Carlo runs.

Validation: membership V = ηᵀ Q(t)⁻¹ η ≤ 1 (docs/funnel.md; src/verify/closed_loop.cc) on 10 000
random states — half at rows of the nominal table (where x̄ is the table row, so the oracle
needs nothing of the library) and half at random times — with Q(t) the first-order hold of the
nodes' physical Q computed by numpy; states are drawn at V = r², r uniform on [0.5, 1.5] (fixed
seed), so about half are inside.  V agrees to 1e-9 relative (the library works in scaled
coordinates, the oracle in physical ones) and membership agrees on every state farther than
1e-9 from the boundary.  verify's recorded V (mc_trajectories.csv) agrees to 1e-9 relative.
"""

import csv
import json
import os
import unittest

import numpy as np

import rcvs
from rcvs_test_util import RUN_DIR, SCENARIO_PATH, require_run, scratch_dir


def foh(times, values, t):
    """First-order hold of values[k] at times[k] (the oracle's own)."""
    j = min(max(np.searchsorted(times, t, side="right") - 1, 0), len(times) - 2)
    s = (t - times[j]) / (times[j + 1] - times[j])
    return (1 - s) * values[j] + s * values[j + 1]


class FunnelTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_run()
        cls.scenario = rcvs.Scenario.load(SCENARIO_PATH)
        cls.path = os.path.join(RUN_DIR, "funnel.json")
        cls.f = rcvs.Funnel.load(cls.path, cls.scenario)
        with open(cls.path) as fh:
            cls.j = json.load(fh)
        cls.node_t = np.array([n["t"] for n in cls.j["nodes"]])
        cls.node_Q = np.array([n["Q"] for n in cls.j["nodes"]])

    def test_times_nodes_and_matrices_match_funnel_json(self):
        f, j = self.f, self.j
        np.testing.assert_array_equal(f.times, self.node_t)
        self.assertEqual(f.t0, 0.0)
        self.assertEqual(f.tf, self.scenario.horizon.duration_s)
        self.assertTrue(f.converged)
        self.assertEqual(f.data["format"], "rcvs.funnel/3")
        Q = f.Q(f.times)
        self.assertEqual(Q.shape, (11, 6, 6))
        np.testing.assert_allclose(Q, self.node_Q, rtol=1e-13, atol=0)
        K = f.K(f.times)
        self.assertEqual(K.shape, (11, 3, 6))
        np.testing.assert_allclose(K, np.array([n["K"] for n in j["nodes"]]), rtol=1e-9, atol=1e-12)
        xbar, ubar = f.nominal(f.times)
        self.assertEqual(xbar.shape, (11, 6))
        self.assertEqual(ubar.shape, (11, 3))
        np.testing.assert_allclose(xbar[:, :3], [n["sigma_nom"] for n in j["nodes"]], atol=1e-12)
        np.testing.assert_allclose(xbar[:, 3:], [n["omega_nom"] for n in j["nodes"]], atol=1e-12)
        np.testing.assert_allclose(ubar, [n["u_nom"] for n in j["nodes"]], atol=1e-12)

    def test_scalar_and_array_times_agree(self):
        f = self.f
        t = np.array([0.0, 3.3, 17.25, 50.0])
        Q = f.Q(t)
        for i, ti in enumerate(t):
            self.assertEqual(f.Q(float(ti)).shape, (6, 6))
            np.testing.assert_array_equal(f.Q(float(ti)), Q[i])
            np.testing.assert_array_equal(f.K(ti), f.K(t)[i])
            np.testing.assert_array_equal(f.nominal(ti)[0], f.nominal(t)[0][i])
        # Q(t) between nodes is the first-order hold of the node matrices.
        np.testing.assert_allclose(Q[1], foh(self.node_t, self.node_Q, 3.3), rtol=1e-12)
        np.testing.assert_allclose(Q[2], foh(self.node_t, self.node_Q, 17.25), rtol=1e-12)
        # A list works as an array does.
        np.testing.assert_array_equal(f.Q([0.0, 3.3]), Q[:2])

    def test_membership_agrees_with_an_independent_evaluation_on_10000_states(self):
        f = self.f
        rng = np.random.default_rng(20260611)
        nom = self.j["nominal"]
        rows_t = np.array(nom["t"])
        rows_x = np.hstack([np.array(nom["sigma_BN"]), np.array(nom["omega_BN_B"])])
        n = 10_000
        idx = rng.integers(0, len(rows_t), n // 2)
        t = np.concatenate([rows_t[idx], rng.uniform(0.0, f.tf, n - n // 2)])
        xbar = np.vstack([rows_x[idx], f.nominal(t[n // 2:])[0]])
        np.testing.assert_array_equal(f.nominal(t[: n // 2])[0], rows_x[idx])  # x̄ at a row is the row
        V_oracle = np.empty(n)
        x = np.empty((n, 6))
        for i in range(n):
            Q = foh(self.node_t, self.node_Q, t[i])
            L = np.linalg.cholesky(Q)
            v = rng.normal(size=6)
            v *= rng.uniform(0.5, 1.5) / np.linalg.norm(v)
            eta = L @ v
            x[i] = xbar[i] + eta
            V_oracle[i] = eta @ np.linalg.solve(Q, eta)
        V = f.V(t, x)
        self.assertEqual(V.shape, (n,))
        np.testing.assert_allclose(V, V_oracle, rtol=1e-9)
        inside = f.contains(t, x)
        self.assertEqual(inside.dtype, np.bool_)
        clear = np.abs(V_oracle - 1.0) > 1e-9
        np.testing.assert_array_equal(inside[clear], (V_oracle <= 1.0)[clear])
        self.assertGreater(inside.sum(), 3000)
        self.assertGreater((~inside).sum(), 3000)
        # The nominal itself is the centre: V = 0.
        self.assertEqual(f.V(12.0, f.nominal(12.0)[0]), 0.0)
        self.assertIs(bool(f.contains(12.0, f.nominal(12.0)[0])), True)

    def test_V_agrees_with_what_verify_recorded(self):
        f = self.f
        with open(os.path.join(RUN_DIR, "mc_trajectories.csv")) as fh:
            rows = [r for r in csv.DictReader(fh) if r["campaign"] == "model"]
        self.assertGreater(len(rows), 100)
        t = np.array([float(r["t"]) for r in rows])
        eta = np.array([[float(r[f"eta_{i}"]) for i in range(1, 7)] for r in rows])
        V_verify = np.array([float(r["V"]) for r in rows])
        x = f.nominal(t)[0] + eta
        np.testing.assert_allclose(f.V(t, x), V_verify, rtol=1e-9, atol=1e-15)
        # verify found every run inside (with its 1e-6 slack); so does contains.
        self.assertTrue(f.contains(t, x, tol=1e-6).all())

    def test_project_and_ellipse(self):
        f = self.f
        c, S = f.project(20.0, [0, 4])
        self.assertEqual(c.shape, (2,))
        self.assertEqual(S.shape, (2, 2))
        Q = f.Q(20.0)
        np.testing.assert_array_equal(S, Q[np.ix_([0, 4], [0, 4])])
        np.testing.assert_array_equal(c, f.nominal(20.0)[0][[0, 4]])
        c1, S1 = f.project(f.times, [3])
        self.assertEqual(c1.shape, (11, 1))
        self.assertEqual(S1.shape, (11, 1, 1))
        np.testing.assert_allclose(S1[:, 0, 0], self.node_Q[:, 3, 3], rtol=1e-13)
        pts = f.ellipse(20.0, [0, 4], points=64)
        self.assertEqual(pts.shape, (64, 2))
        d = pts - c
        np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(S), d), 1.0, rtol=1e-9)
        np.testing.assert_allclose(pts[0], pts[-1], atol=1e-15)
        # The shadow contains the projection of every state of the funnel: the extreme point of
        # E(t) along a direction in the (0, 4) plane lies on the ellipse.
        w = np.zeros(6)
        w[[0, 4]] = [0.3, -0.8]
        x_ext = f.nominal(20.0)[0] + Q @ w / np.sqrt(w @ Q @ w)
        self.assertAlmostEqual(float(f.V(20.0, x_ext)), 1.0, places=9)
        z = x_ext[[0, 4]] - c
        self.assertAlmostEqual(float(z @ np.linalg.solve(S, z)), 1.0, places=9)

    def test_bad_input_raises_input_error_naming_the_argument(self):
        f = self.f
        x0 = f.nominal(1.0)[0]
        cases = [
            (lambda: f.V(1.0, np.zeros(5)), r"^x: expected shape \(6,\) or \(N, 6\), got shape \(5,\)$"),
            (lambda: f.V(1.0, np.zeros((4, 3))), r"^x: expected shape \(6,\) or \(N, 6\), got shape \(4, 3\)$"),
            (lambda: f.V(np.zeros(3), np.zeros((4, 6))), r"^x: has 4 rows but t has 3 times"),
            (lambda: f.Q(np.zeros((2, 2))), r"^t: expected a number or a 1-D array"),
            (lambda: f.Q(60.0), r"^t: 60 s is outside the funnel's horizon \[0, 50\] s$"),
            (lambda: f.Q(float("nan")), r"^t: times must be finite"),
            (lambda: f.V("soon", x0), r"^t: expected numbers, got str$"),
            (lambda: f.project(1.0, [0, 6]), r"^axes: 6 is not a state index"),
            (lambda: f.project(1.0, [1, 1]), r"^axes: index 1 is repeated$"),
            (lambda: f.ellipse(1.0, [0, 1, 2]), r"^axes: ellipse\(\) needs exactly two"),
        ]
        for call, pattern in cases:
            with self.subTest(pattern=pattern):
                with self.assertRaisesRegex(rcvs.InputError, pattern):
                    call()
        # Broadcasting that is allowed: one state for many times, many states at one time.
        self.assertEqual(f.V(np.array([1.0, 2.0]), x0).shape, (2,))
        self.assertEqual(f.V(1.0, np.vstack([x0, x0])).shape, (2,))

    def test_load_errors_name_the_file(self):
        with self.assertRaisesRegex(rcvs.InputError, r"nowhere/funnel\.json: missing \(written by `rcvs synthesize`"):
            rcvs.Funnel.load("/nowhere/funnel.json", self.scenario)
        # The default scenario has 26 nodes, the tiny run 11.
        with self.assertRaisesRegex(rcvs.InputError, r"funnel\.json: has 11 nodes, the scenario has 26$"):
            rcvs.Funnel.load(self.path)
        # Same node count, other horizon: the node times give it away.
        other = self.scenario.with_overrides({"horizon.duration_s": 40.0})
        with self.assertRaisesRegex(rcvs.InputError, r"nodes\[1\]\.t = 5 s, but the scenario puts that node at 4 s"):
            rcvs.Funnel.load(self.path, other)
        d = scratch_dir("funnel_bad")
        with open(os.path.join(RUN_DIR, "nominal.csv")) as src, open(os.path.join(d, "nominal.csv"), "w") as dst:
            dst.write(src.read())
        with open(os.path.join(d, "funnel.json"), "w") as fh:
            fh.write("{ not json")
        with self.assertRaisesRegex(rcvs.InputError, r"funnel\.json: not valid JSON"):
            rcvs.Funnel.load(os.path.join(d, "funnel.json"), self.scenario)
        broken = dict(self.j)
        broken["nodes"] = [dict(n) for n in self.j["nodes"]]
        del broken["nodes"][3]["Y"]
        with open(os.path.join(d, "funnel.json"), "w") as fh:
            json.dump(broken, fh)
        with self.assertRaisesRegex(rcvs.InputError, r"funnel\.json: nodes\[3\]\.Y: missing"):
            rcvs.Funnel.load(os.path.join(d, "funnel.json"), self.scenario)
        # Extra keys (fields added by later versions) are ignored.
        extra = dict(self.j)
        extra["a_future_field"] = {"nonlinearity": [1, 2, 3]}
        with open(os.path.join(d, "funnel.json"), "w") as fh:
            json.dump(extra, fh)
        g = rcvs.Funnel.load(os.path.join(d, "funnel.json"), self.scenario)
        np.testing.assert_array_equal(g.Q(7.0), self.f.Q(7.0))

    def test_propagate_matches_closed_form_rotations(self):
        s = self.scenario  # the default inertia 900 I: Euler's equations decouple
        spin = rcvs.propagate(s, [0, 0, 0, 0, 0, 0.01], [0, 0, 0], 10.0)
        # Torque-free spin about z: σ = tan(θ/4) ẑ with θ = |ω| t (the MRP of a principal rotation).
        np.testing.assert_allclose(spin, [0, 0, np.tan(0.1 / 4), 0, 0, 0.01], rtol=0, atol=1e-12)
        # Constant torque from rest: ω = u t / J, θ = u t² / (2 J).
        push = rcvs.propagate(s, np.zeros(6), [0.9, 0, 0], 2.0)
        np.testing.assert_allclose(push, [np.tan(0.5 * 0.001 * 4.0 / 4), 0, 0, 0.002, 0, 0], rtol=0, atol=1e-12)
        with self.assertRaisesRegex(rcvs.InputError, r"^dt: -1 s must be > 0$"):
            rcvs.propagate(s, np.zeros(6), np.zeros(3), -1.0)
        with self.assertRaisesRegex(rcvs.InputError, r"^u: expected shape \(3,\)"):
            rcvs.propagate(s, np.zeros(6), np.zeros(6), 1.0)

    def test_a_closed_loop_from_inside_stays_inside(self):
        # The certificate's claim, through the Python API: u = ū + K (x − x̄) held at 50 Hz on the
        # nonlinear dynamics, started at V = 0.81, never leaves E(t) (no perception error here).
        f = self.f
        g = rcvs.GainSchedule.load(os.path.join(RUN_DIR, "gains.csv"))
        rng = np.random.default_rng(3)
        v = rng.normal(size=6)
        x = f.nominal(0.0)[0] + np.linalg.cholesky(f.Q(0.0)) @ (0.9 * v / np.linalg.norm(v))
        self.assertAlmostEqual(float(f.V(0.0, x)), 0.81, places=9)
        dt = 0.02
        V = []
        for k in range(int(round(f.tf / dt))):
            t = k * dt
            V.append(float(f.V(t, x)))
            x = rcvs.propagate(f.scenario, x, g.control(t, x - f.nominal(t)[0]), dt)
        V.append(float(f.V(f.tf, x)))
        self.assertLessEqual(max(V), 1.0)
        self.assertLess(V[-1], V[0])

    def test_help_is_useful(self):
        doc = rcvs.Funnel.__doc__
        self.assertIn("V = ", doc)
        for name in ["load", "Q", "K", "nominal", "V", "contains", "project", "ellipse"]:
            self.assertTrue(getattr(rcvs.Funnel, name).__doc__.strip(), name)


if __name__ == "__main__":
    unittest.main()
