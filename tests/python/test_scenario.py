"""rcvs.Scenario: construction, field access, overrides, TOML round trips and validation.

Every error is compared with the message of the CLI (`rcvs scenario --check FILE`) on the same
input, so Python and the CLI cannot drift apart.
"""

import os
import pickle
import unittest

import rcvs
from rcvs_test_util import SCENARIO_PATH, cli, cli_error_message, scratch_dir


class ScenarioTest(unittest.TestCase):
    def setUp(self):
        self.dir = scratch_dir("scenario")

    def write(self, name, text):
        path = os.path.join(self.dir, name)
        with open(path, "w") as f:
            f.write(text)
        return path

    def test_default_matches_the_clis_default_and_reads_fields(self):
        s = rcvs.Scenario.default()
        self.assertEqual(s, rcvs.Scenario())
        status, out, _ = cli("scenario", "--print-default")
        self.assertEqual(status, 0)
        self.assertEqual(rcvs.Scenario.from_toml(out), s)
        self.assertEqual(s.to_toml(comments=True), out)
        self.assertEqual(s["camera.fov_deg"], 40.0)
        self.assertEqual(s.camera.width_px, 128)
        self.assertIsInstance(s.camera.width_px, int)
        self.assertEqual(s["synthesis.solver"], "sdpa")
        self.assertIs(s["render.noise"], True)
        self.assertEqual(s["ego.inertia_kg_m2"], [[900.0, 0.0, 0.0], [0.0, 900.0, 0.0], [0.0, 0.0, 900.0]])
        camera = s["camera"]  # a section reads as a dict of its fields
        self.assertEqual({k: camera[k] for k in ("fov_deg", "width_px", "height_px")},
                         {"fov_deg": 40.0, "width_px": 128, "height_px": 128})
        self.assertEqual(set(camera), {line.split(" = ")[0] for line in s.to_toml().split("[camera]\n")[1]
                                       .split("\n[")[0].splitlines() if " = " in line})
        self.assertEqual(list(s.to_dict().keys()), rcvs.Scenario.sections())
        s.validate()

    def test_load_matches_the_clis_check(self):
        s = rcvs.Scenario.load(SCENARIO_PATH)
        status, out, _ = cli("scenario", "--check", SCENARIO_PATH)
        self.assertEqual(status, 0)
        self.assertEqual(s.to_toml(), out)
        self.assertEqual(s.horizon.nodes, 11)
        self.assertEqual(s.camera.fov_deg, 40.0)  # not in the file: the default

    def test_with_overrides_sets_fields_of_every_type_and_leaves_the_original(self):
        s = rcvs.Scenario.default()
        t = s.with_overrides({
            "camera.fov_deg": 30,  # an int for a float field, as in TOML
            "horizon.nodes": 11,
            "render.noise": False,
            "synthesis.solver": "dsdp",
            "render.sun_direction_N": [0.0, 0.0, 1.0],
            "ego.inertia_kg_m2": [[800.0, 0.0, 0.0], [0.0, 900.0, 0.0], [0.0, 0.0, 1000.0]],
            "orbit.altitude_m": 500e3 + 1 / 3,  # repr round-trips the double exactly
        })
        self.assertEqual(s.camera.fov_deg, 40.0)
        self.assertEqual(t.camera.fov_deg, 30.0)
        self.assertEqual(t.horizon.nodes, 11)
        self.assertIs(t["render.noise"], False)
        self.assertEqual(t["synthesis.solver"], "dsdp")
        self.assertEqual(t["render.sun_direction_N"], [0.0, 0.0, 1.0])
        self.assertEqual(t["ego.inertia_kg_m2"][2][2], 1000.0)
        self.assertEqual(t["orbit.altitude_m"], 500e3 + 1 / 3)
        # Its TOML gives it back, and so does pickle.
        self.assertEqual(rcvs.Scenario.from_toml(t.to_toml()), t)
        self.assertEqual(pickle.loads(pickle.dumps(t)), t)
        # numpy values work like Python's.
        import numpy as np
        u = s.with_overrides({"camera.fov_deg": np.float64(30.0), "horizon.nodes": np.int64(11),
                              "render.sun_direction_N": np.array([0.0, 0.0, 1.0])})
        self.assertEqual(u.camera.fov_deg, 30.0)
        self.assertEqual(u.horizon.nodes, 11)

    def test_bad_fields_raise_input_error_with_the_clis_message(self):
        cases = {
            "unknown_key.toml": "[camera]\nfov_degs = 30\n",
            "out_of_range.toml": "[camera]\nfov_deg = -5\n",
            "wrong_type.toml": "[horizon]\nnodes = \"many\"\n",
            "unknown_section.toml": "[camra]\nfov_deg = 30\n",
            "not_toml.toml": "[camera\n",
        }
        for name, text in cases.items():
            path = self.write(name, text)
            expected = cli_error_message("scenario", "--check", path)
            with self.subTest(name=name):
                with self.assertRaises(rcvs.InputError) as e:
                    rcvs.Scenario.load(path)
                self.assertEqual(str(e.exception), expected)
                self.assertNotIn("\n", str(e.exception))
                self.assertIn(os.path.basename(path), str(e.exception))  # names the file
                with self.assertRaises(rcvs.InputError) as e2:
                    rcvs.Scenario.from_toml(text, source=path)
                self.assertEqual(str(e2.exception), expected)

    def test_missing_file_raises_the_clis_message(self):
        path = os.path.join(self.dir, "does_not_exist.toml")
        with self.assertRaises(rcvs.InputError) as e:
            rcvs.Scenario.load(path)
        self.assertEqual(str(e.exception), cli_error_message("scenario", "--check", path))
        self.assertIn("does_not_exist.toml", str(e.exception))

    def test_bad_overrides_name_the_field(self):
        s = rcvs.Scenario.default()
        with self.assertRaisesRegex(rcvs.InputError, r"camera\.fov_deg"):
            s.with_overrides({"camera.fov_deg": -5})
        with self.assertRaisesRegex(rcvs.InputError, r"camera\.fov_deg"):
            s.with_overrides({"camera.fov_deg": float("nan")})
        with self.assertRaisesRegex(rcvs.InputError, r"fov_degs"):
            s.with_overrides({"camera.fov_degs": 30})
        with self.assertRaisesRegex(rcvs.InputError, r"section\.key"):
            s.with_overrides({"fov_deg": 30})
        with self.assertRaisesRegex(rcvs.InputError, r"^override: camera\.fov_deg: cannot be set from a Python NoneType"):
            s.with_overrides({"camera.fov_deg": None})
        with self.assertRaisesRegex(rcvs.InputError, r"^scenario: no field 'camera\.fov' "):
            s["camera.fov"]
        with self.assertRaisesRegex(rcvs.InputError, r"^scenario: no section 'camra' "):
            s["camra"]
        with self.assertRaises(AttributeError):
            s.camra


if __name__ == "__main__":
    unittest.main()
