"""rcvs.render, rcvs.PoseNet, rcvs.PerceptionMap and rcvs.gyro_measurement on the tiny run.

rcvs.render at a row time of the nominal is compared pixel for pixel with `rcvs render` (same
pose, same sensor-noise seed); the CNN of the tiny run (2 epochs, so only its interface and
consistency are tested, not its accuracy, which tests/perception covers) must give proper
rotations and the same poses in a batch as one by one; the composed map must pass the gyro
through and return the short MRP set; bad arrays raise rcvs.InputError naming the shape.
"""

import os
import unittest

import numpy as np

import rcvs
from rcvs_test_util import RUN_DIR, SCENARIO_PATH, cli, require_run, scratch_dir


class RenderTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.s = rcvs.Scenario.load(SCENARIO_PATH)

    def test_render_matches_the_cli_pixel_for_pixel(self):
        d = scratch_dir("render")
        png = os.path.join(d, "t10.png")
        status, _, err = cli("render", "--t", "10", "--scenario", SCENARIO_PATH, "--out", d, "--out-png", png,
                             "--quiet")
        self.assertEqual(status, 0, err)
        import matplotlib.image
        cli_img = np.round(matplotlib.image.imread(png)[:, :, :3] * 255.0).astype(np.uint8)
        img = rcvs.render(self.s, 10.0)
        self.assertEqual(img.dtype, np.uint8)
        self.assertEqual(img.shape, (64, 64, 3))
        np.testing.assert_array_equal(img, cli_img)
        # The target is in view and lit: a few dozen bright pixels of the 64 x 64 on black space.
        self.assertGreater(img.max(), 100)
        self.assertGreater((img.max(axis=2) > 30).sum(), 10)

    def test_batches_states_and_determinism(self):
        s = self.s
        one = rcvs.render(s, 10.0)
        np.testing.assert_array_equal(one, rcvs.render(s, 10.0))
        np.testing.assert_array_equal(one, rcvs.render(SCENARIO_PATH, 10.0))  # a path is a scenario too
        two = rcvs.render(s, np.array([5.0, 10.0]), threads=2)
        self.assertEqual(two.shape, (2, 64, 64, 3))
        np.testing.assert_array_equal(two[1], one)
        # The nominal state at a row time gives the nominal image; a turned camera another one.
        f = rcvs.Funnel.load(os.path.join(RUN_DIR, "funnel.json"), s)
        x = f.nominal(10.0)[0]
        np.testing.assert_array_equal(rcvs.render(s, 10.0, state=x), one)
        turned = x.copy()
        turned[2] += 0.02  # ≈ 9° about z_B
        self.assertFalse(np.array_equal(rcvs.render(s, 10.0, state=turned), one))
        both = rcvs.render(s, 10.0, state=np.vstack([x, turned]))
        self.assertEqual(both.shape, (2, 64, 64, 3))
        np.testing.assert_array_equal(both[0], one)
        # Another noise seed: other noise, same scene.
        other = rcvs.render(s, 10.0, noise_seed=99).astype(float)
        self.assertFalse(np.array_equal(other, one))
        self.assertLess(abs(other.mean() - one.mean()), 2.0)

    def test_bad_input(self):
        with self.assertRaisesRegex(rcvs.InputError, r"^t: 60 s is outside the nominal trajectory \[0, 50\] s"):
            rcvs.render(self.s, 60.0)
        with self.assertRaisesRegex(rcvs.InputError, r"^state: expected shape \(6,\) or \(N, 6\), got shape \(3,\)$"):
            rcvs.render(self.s, 1.0, state=np.zeros(3))
        with self.assertRaisesRegex(rcvs.InputError, r"^threads: 0 is not in 1\.\.256$"):
            rcvs.render(self.s, 1.0, threads=0)
        with self.assertRaisesRegex(rcvs.InputError,
                                    r"^scenario: expected an rcvs\.Scenario, a scenario file path or None, got int$"):
            rcvs.render(42, 1.0)


class PoseNetTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        require_run()
        cls.s = rcvs.Scenario.load(SCENARIO_PATH)
        cls.model = os.path.join(RUN_DIR, "model.rcvsnet")
        cls.net = rcvs.PoseNet.load(cls.model, cls.s)
        cls.t = np.array([0.0, 12.5, 25.0, 40.0])
        cls.images = rcvs.render(cls.s, cls.t)

    def test_predict_gives_rotations_and_batches_agree(self):
        self.assertEqual((self.net.width_px, self.net.height_px), (64, 64))
        p = self.net.predict(self.images)
        self.assertEqual(p["r_TB_C"].shape, (4, 3))
        self.assertEqual(p["dcm_CT"].shape, (4, 3, 3))
        for R in p["dcm_CT"]:
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
            self.assertAlmostEqual(np.linalg.det(R), 1.0, places=9)
        # The target is in front of the camera (+x_C) at roughly the relative orbit's range.
        self.assertTrue((p["r_TB_C"][:, 0] > 0).all(), p["r_TB_C"])
        single = self.net.predict(self.images[1])
        self.assertEqual(single["r_TB_C"].shape, (3,))
        np.testing.assert_allclose(single["r_TB_C"], p["r_TB_C"][1], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(single["dcm_CT"], p["dcm_CT"][1], atol=1e-5)

    def test_perception_map_passes_the_gyro_through(self):
        pm = rcvs.PerceptionMap.load(self.model, self.s)
        omega = np.array([1e-3, -2e-3, 5e-4])
        x_hat = pm.measure(self.images, self.t, omega)
        self.assertEqual(x_hat.shape, (4, 6))
        np.testing.assert_array_equal(x_hat[:, 3:], np.tile(omega, (4, 1)))
        self.assertTrue((np.linalg.norm(x_hat[:, :3], axis=1) <= 1.0).all())  # the short MRP set
        one = pm.measure(self.images[2], 25.0, omega)
        self.assertEqual(one.shape, (6,))
        np.testing.assert_allclose(one, x_hat[2], atol=1e-5)
        # The gyro model: bounded error, the same reading for the same (seed, counter).
        w = np.array([0.01, -0.005, 0.002])
        g = rcvs.gyro_measurement(self.s, w, 3, 17)
        np.testing.assert_array_equal(g, rcvs.gyro_measurement(self.s, w, 3, 17))
        self.assertFalse(np.array_equal(g, rcvs.gyro_measurement(self.s, w, 3, 18)))
        bound = self.s.gyro.bias_max_rad_s + 3 * self.s.gyro.noise_sigma_rad_s
        self.assertTrue((np.abs(g - w) <= bound + 1e-15).all())
        with self.assertRaisesRegex(rcvs.InputError, r"^t: has 3 entries for 4 images$"):
            pm.measure(self.images, self.t[:3], omega)

    def test_bad_images_and_models(self):
        with self.assertRaisesRegex(rcvs.InputError,
                                    r"^images: expected shape \(N, 64, 64, 3\) or \(64, 64, 3\), got \(32, 32, 3\)$"):
            self.net.predict(np.zeros((32, 32, 3), dtype=np.uint8))
        with self.assertRaisesRegex(rcvs.InputError, r"^images: expected dtype uint8 \(8-bit RGB\), got float64$"):
            self.net.predict(self.images.astype(np.float64))
        with self.assertRaisesRegex(rcvs.InputError, r"^images: expected a numpy uint8 array"):
            self.net.predict([[1, 2, 3]])
        with self.assertRaisesRegex(rcvs.InputError, r"model\.rcvsnet"):
            rcvs.PoseNet.load(self.model)  # the default scenario's 128x128 camera
        with self.assertRaisesRegex(rcvs.InputError, r"/nowhere/model\.rcvsnet"):
            rcvs.PoseNet.load("/nowhere/model.rcvsnet", self.s)


if __name__ == "__main__":
    unittest.main()
