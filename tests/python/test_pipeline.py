"""The stage functions and rcvs.run on the tiny scenario (tests/python/tiny.toml).

Runs every stage function once, in data-flow order, into the shared run directory RCVS_TEST_RUN
(the ctest fixture python_tiny_run the other Python tests read), checks each returned summary
against the artifact it summarises, then rcvs.run on the same directory (everything cached),
from_stage (redo from a stage) and the errors of bad calls, with the CLI's messages.
"""

import csv
import json
import os
import shutil
import unittest

import rcvs
from rcvs_test_util import RUN_DIR, SCENARIO_PATH, cli, cli_error_message, cli_failure_message, scratch_dir

STAGES = ["nominal", "dataset", "train", "errmodel", "synthesize", "verify", "report"]


class StageFunctions(unittest.TestCase):
    """One ordered test: the stages must run in order into one directory."""

    @classmethod
    def setUpClass(cls):
        shutil.rmtree(RUN_DIR, ignore_errors=True)
        cls.scenario = rcvs.Scenario.load(SCENARIO_PATH)

    def test_every_stage_in_order_then_run_and_from_stage(self):
        self.assertEqual(rcvs.stages(), STAGES)
        results = {}
        for name in STAGES:
            r = getattr(rcvs, name)(self.scenario, RUN_DIR, threads=2, quiet=True)
            self.assertEqual(r["stage"], name)
            self.assertEqual(r["status"], 0, f"{name}: {r}")
            self.assertTrue(r["passed"])
            self.assertFalse(r["skipped"], name)
            self.assertGreater(r["seconds"], 0.0)
            results[name] = r["summary"]

        nominal = results["nominal"]
        with open(os.path.join(RUN_DIR, "nominal.csv")) as f:
            rows = list(csv.DictReader(f))
        self.assertEqual(nominal["rows"], len(rows))
        peak = max(abs(float(r[f"u_B_{i}"])) for r in rows for i in (1, 2, 3))
        self.assertAlmostEqual(nominal["peak_torque_Nm"], peak, places=12)
        self.assertEqual(nominal["acceptance"], "passed")

        # tiny.toml: S0 10 stamps x 4, S1 3 stamps x (4 + 1 on the nominal), S2 3 x 2.
        self.assertEqual(results["dataset"]["S0"], {"images": 40, "stamps": 10, "in_view": 40})
        self.assertEqual(results["dataset"]["S1"]["images"], 15)
        self.assertEqual(results["dataset"]["S2"]["images"], 6)

        self.assertEqual(results["train"]["epochs"], 2)
        self.assertTrue(os.path.exists(results["train"]["model"]))

        with open(os.path.join(RUN_DIR, "error_model.json")) as f:
            em = json.load(f)
        self.assertAlmostEqual(results["errmodel"]["s_max"], max(st["s"] for st in em["stamps"]), places=14)

        with open(os.path.join(RUN_DIR, "funnel.json")) as f:
            funnel = json.load(f)
        self.assertEqual(results["synthesize"]["funnel"]["converged"], funnel["converged"])
        self.assertTrue(funnel["converged"])
        self.assertGreater(results["synthesize"]["funnel"]["entry_volume"], 0.0)

        with open(os.path.join(RUN_DIR, "verify.json")) as f:
            ver = json.load(f)
        self.assertTrue(results["verify"]["certified"])
        self.assertEqual(results["verify"]["monte_carlo"]["model"]["runs"], 40)
        self.assertEqual(results["verify"]["monte_carlo"]["model"], ver["monte_carlo"]["model"])
        self.assertTrue(os.path.exists(results["report"]["html"]))

        # The same scenario again: every stage is current.
        again = rcvs.run(self.scenario, RUN_DIR, quiet=True)
        self.assertEqual(again["status"], 0)
        self.assertEqual([s["stage"] for s in again["stages"]], STAGES)
        self.assertTrue(all(s["skipped"] for s in again["stages"]), again["stages"])
        self.assertEqual(again["summary"], rcvs.run_summary(RUN_DIR))
        self.assertTrue(again["summary"]["verify"]["certified"])

        # A cached stage function still reports its summary.
        cached = rcvs.verify(self.scenario, RUN_DIR, quiet=True)
        self.assertTrue(cached["skipped"])
        self.assertEqual(cached["summary"], results["verify"])

        # from_stage redoes that stage and every later one; earlier ones stay cached.
        redo = rcvs.run(self.scenario, RUN_DIR, from_stage="report", quiet=True)
        self.assertEqual([s["skipped"] for s in redo["stages"]], [True] * 6 + [False])

    def test_bad_calls_raise_with_the_clis_messages(self):
        empty = scratch_dir("empty_run")
        # A stage without its upstream artifact: the CLI's message, word for word.
        with self.assertRaises(rcvs.InputError) as e:
            rcvs.synthesize(self.scenario, empty, quiet=True)
        self.assertEqual(str(e.exception),
                         cli_error_message("synthesize", "--out", empty, "--quiet", "--scenario", SCENARIO_PATH))
        self.assertIn("nominal.csv", str(e.exception))
        with self.assertRaises(rcvs.InputError) as e:
            rcvs.run(self.scenario, empty, from_stage="nope", quiet=True)
        self.assertEqual(str(e.exception), cli_error_message("run", "--out", empty, "--from", "nope", "--quiet"))
        with self.assertRaisesRegex(rcvs.InputError, r"^threads: 0 is not in 1\.\.256$"):
            rcvs.nominal(self.scenario, empty, threads=0)
        with self.assertRaisesRegex(rcvs.InputError, "^out: "):
            rcvs.nominal(self.scenario, "")
        # InputError is a ValueError, RunError a RuntimeError.
        self.assertTrue(issubclass(rcvs.InputError, ValueError))
        self.assertTrue(issubclass(rcvs.RunError, RuntimeError))

    def test_a_failed_stage_returns_status_1_and_a_failed_run_raises_run_error(self):
        # A torque limit the slowest slew of the torque budget needs more than (docs/nominal.md
        # § Torque budget): the nominal is refused with the honest "no" (status 1, as the CLI's
        # exit status), and the synthesis cannot build R_max around a nominal torque at the limit
        # (RunError, the CLI's "rcvs: failed: ...").
        d = scratch_dir("saturated")
        path = os.path.join(d, "saturated.toml")
        with open(path, "w") as f:
            f.write("[horizon]\nnodes = 11\n[constraints]\nu_max_Nm = 0.3\n"
                    "[synthesis]\nerror_model = \"synthetic\"\nmu_search = false\noffset_budget_search = false\n")
        s = rcvs.Scenario.load(path)
        r = rcvs.nominal(s, os.path.join(d, "py"), quiet=True)
        self.assertEqual((r["status"], r["passed"], r["skipped"]), (1, False, False))
        self.assertIn("the nominal slew alone needs 0.511 N m against constraints.u_max_Nm = 0.3",
                      r["summary"]["acceptance"])
        self.assertTrue(r["summary"]["saturated"])
        with self.assertRaises(rcvs.RunError) as e:
            rcvs.synthesize(s, os.path.join(d, "py"), quiet=True)
        cli("nominal", "--scenario", path, "--out", os.path.join(d, "cli"), "--quiet")
        self.assertEqual(str(e.exception),
                         cli_failure_message("synthesize", "--scenario", path, "--out", os.path.join(d, "cli"), "--quiet"))
        self.assertIn("R_max at node", str(e.exception))
        # run stops at the failed stage.
        whole = rcvs.run(s, os.path.join(d, "run"), quiet=True)
        self.assertEqual(whole["status"], 1)
        self.assertEqual([st["stage"] for st in whole["stages"]], ["nominal"])

    def test_quiet_is_restored_after_a_call(self):
        rcvs.set_quiet(False)
        empty = scratch_dir("quiet_run")
        rcvs.nominal(None, empty, quiet=True)  # None: the default scenario
        self.assertFalse(rcvs.quiet())
        rcvs.set_quiet(True)
        self.assertTrue(rcvs.quiet())
        status, _, _ = cli("nominal", "--out", empty, "--quiet")
        self.assertEqual(status, 0)
        self.assertTrue(rcvs.nominal(None, empty)["skipped"], "the CLI and Python share the stage cache")
        rcvs.set_quiet(False)


if __name__ == "__main__":
    unittest.main()
