"""rcvs.GainSchedule on the tiny run's gains.csv and nominal.csv.

Validation: u(t, y) against an independent numpy evaluation of the law of docs/export.md
(Q, Y first-order hold between the gains.csv rows, K = Y Q⁻¹ by numpy.linalg.solve — or, for the
fixed tracking gain, whose gains.csv has K columns, the first-order hold of K itself — ū linear
between the nominal.csv rows) at 500 random (t, y) and every node, to 1e-12 (absolute, N·m;
|u| ≲ 2 N·m); the gain against Funnel.K (the Eigen path of funnel.json) to 1e-9 relative; and the
printed output of the C++ example examples/gain_schedule_example.cc (the header compiled on its
own) to its 6 printed decimals.
"""

import csv
import os
import re
import subprocess
import unittest

import numpy as np

import rcvs
from rcvs_test_util import GAIN_SCHEDULE_EXAMPLE, RUN_DIR, SCENARIO_PATH, require_run, scratch_dir


def read_csv(path):
    with open(path) as fh:
        r = csv.reader(fh)
        header = next(r)
        return header, np.array([[float(v) for v in row] for row in r if row])


class ReferenceSchedule:
    """The law of docs/export.md, evaluated with numpy only."""

    def __init__(self, gains_csv, nominal_csv):
        gh, g = read_csv(gains_csv)
        self.t = g[:, 0]
        self.Q = g[:, 1:37].reshape(-1, 6, 6)
        self.Y = g[:, 37:55].reshape(-1, 3, 6)
        self.K = g[:, gh.index("K_11"):gh.index("K_11") + 18].reshape(-1, 3, 6) if "K_11" in gh else None
        header, n = read_csv(nominal_csv)
        self.tn = n[:, header.index("t")]
        c = header.index("u_B_1")
        self.u = n[:, c:c + 3]

    @staticmethod
    def hold(times, values, t):
        if t <= times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        j = np.searchsorted(times, t, side="right") - 1
        s = (t - times[j]) / (times[j + 1] - times[j])
        return (1 - s) * values[j] + s * values[j + 1]

    def gain(self, t):
        if self.K is not None:  # the fixed tracking gain: its own first-order hold
            return self.hold(self.t, self.K, t)
        Q = self.hold(self.t, self.Q, t)
        Y = self.hold(self.t, self.Y, t)
        return np.linalg.solve(Q, Y.T).T  # K Q = Y, Q symmetric

    def control(self, t, y):
        return self.hold(self.tn, self.u, t) + self.gain(t) @ y


class GainScheduleTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_run()
        cls.gains = os.path.join(RUN_DIR, "gains.csv")
        cls.nominal = os.path.join(RUN_DIR, "nominal.csv")
        cls.g = rcvs.GainSchedule.load(cls.gains, cls.nominal)
        cls.ref = ReferenceSchedule(cls.gains, cls.nominal)

    def test_control_agrees_with_an_independent_evaluation(self):
        rng = np.random.default_rng(7)
        t = np.concatenate([self.ref.t, rng.uniform(0.0, 50.0, 500)])
        y = rng.normal(size=(len(t), 6)) * np.array([1e-2] * 3 + [1e-3] * 3)
        u = self.g.control(t, y)
        self.assertEqual(u.shape, (len(t), 3))
        u_ref = np.array([self.ref.control(ti, yi) for ti, yi in zip(t, y)])
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-12)
        K = self.g.gain(t)
        self.assertEqual(K.shape, (len(t), 3, 6))
        K_ref = np.array([self.ref.gain(ti) for ti in t])
        np.testing.assert_allclose(K, K_ref, rtol=1e-10, atol=1e-12 * np.abs(K_ref).max())
        np.testing.assert_allclose(self.g.nominal_torque(t), [self.ref.hold(self.ref.tn, self.ref.u, ti) for ti in t],
                                   rtol=0, atol=1e-15)
        # Scalar in, scalar out; one y for all times.
        self.assertEqual(self.g.control(10.0, y[0]).shape, (3,))
        np.testing.assert_array_equal(self.g.control(t[:3], y[0]), [self.g.control(ti, y[0]) for ti in t[:3]])
        self.assertEqual(self.g.t0, 0.0)
        self.assertEqual(self.g.tf, 50.0)

    def test_predict_agrees_with_a_numpy_integration(self):
        # y between frames: dy/dt = (A(t) + B K(t)) y, A the FOH of the A_ij columns, B the B_ij ones.
        header, g = read_csv(self.gains)
        a0, b0 = header.index("A_11"), header.index("B_11")
        A = g[:, a0:a0 + 36].reshape(-1, 6, 6)
        B = g[0, b0:b0 + 18].reshape(6, 3)

        def rate(t, y):
            return (self.ref.hold(self.ref.t, A, t) + B @ self.ref.gain(t)) @ y

        y_k = np.array([2e-3, -1e-3, 5e-4, 3e-4, -2e-4, 1e-4])
        t_k, h = 9.9, 1e-3
        ts = t_k + np.array([0.0, 0.05, 0.2])
        y, at, ref = y_k.copy(), t_k, []
        for t in ts:
            while at < t - 1e-12:
                k1 = rate(at, y)
                k2 = rate(at + h / 2, y + h / 2 * k1)
                k3 = rate(at + h / 2, y + h / 2 * k2)
                k4 = rate(at + h, y + h * k3)
                y, at = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), at + h
            ref.append(y.copy())
        p = self.g.predict(t_k, y_k, ts)
        self.assertEqual(p.shape, (3, 6))
        np.testing.assert_allclose(p, ref, rtol=0, atol=1e-9 * np.abs(y_k).max())
        self.assertGreater(np.abs(p[2] - y_k).max(), 1e-6)  # the prediction moved y
        self.assertEqual(self.g.predict(t_k, y_k, t_k + 0.1).shape, (6,))
        with self.assertRaisesRegex(rcvs.InputError, r"t >= t_k"):
            self.g.predict(t_k, y_k, t_k - 1.0)

    def test_gain_agrees_with_the_funnel(self):
        f = rcvs.Funnel.load(os.path.join(RUN_DIR, "funnel.json"), rcvs.Scenario.load(SCENARIO_PATH))
        t = np.linspace(0.0, 50.0, 37)
        K = self.g.gain(t)
        np.testing.assert_allclose(K, f.K(t), rtol=1e-9, atol=1e-12 * np.abs(K).max())

    def test_agrees_with_the_compiled_header_example(self):
        y = np.array([1e-3, -5e-4, 2e-4, 1e-4, 0.0, -2e-4])  # the example's deviation
        for t in (0.0, 10.0, 33.3):
            out = subprocess.run([GAIN_SCHEDULE_EXAMPLE, RUN_DIR, repr(t)], capture_output=True, text=True,
                                 check=True).stdout
            m = re.search(r"u_nom = \[(\S+) (\S+) (\S+)\] N m  u = \[(\S+) (\S+) (\S+)\]", out)
            self.assertIsNotNone(m, out)
            printed = np.array([float(v) for v in m.groups()])
            mine = np.concatenate([self.g.nominal_torque(t), self.g.control(t, y)])
            np.testing.assert_allclose(mine, printed, rtol=0, atol=5e-7 + 1e-12)

    def test_bad_files_and_shapes_raise_input_error(self):
        d = scratch_dir("gains_bad")
        with self.assertRaisesRegex(rcvs.InputError, r"^/nowhere/gains\.csv: cannot open$"):
            rcvs.GainSchedule.load("/nowhere/gains.csv", self.nominal)
        bad = os.path.join(d, "gains.csv")
        with open(self.gains) as src:
            src_lines = src.read().splitlines()
        lines = list(src_lines)
        lines[2] = lines[2].replace(",", ",x", 1)
        with open(bad, "w") as fh:
            fh.write("\n".join(lines) + "\n")
        with self.assertRaisesRegex(rcvs.InputError, r"gains\.csv:3: 'x.*' is not a number$"):
            rcvs.GainSchedule.load(bad, self.nominal)
        # nominal.csv defaults to the one beside gains.csv (none here).
        good = os.path.join(d, "alone_gains.csv")
        with open(good, "w") as fh:
            fh.write("\n".join(src_lines) + "\n")
        with self.assertRaisesRegex(rcvs.InputError, r"/nominal\.csv: cannot open$"):
            rcvs.GainSchedule.load(good)
        with self.assertRaisesRegex(rcvs.InputError, r"^y: expected shape \(6,\) or \(N, 6\), got shape \(3,\)$"):
            self.g.control(1.0, np.zeros(3))
        np.testing.assert_array_equal(rcvs.GainSchedule.load(self.gains).control(5.0, np.zeros(6)),
                                      self.g.nominal_torque(5.0))


if __name__ == "__main__":
    unittest.main()
