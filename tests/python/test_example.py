"""examples/python/funnel_plot.py on the tiny run: it exits 0, writes a PNG of the expected size
with more than a blank page in it, and its closed-loop runs stay inside the funnel."""

import os
import re
import subprocess
import sys
import unittest

from rcvs_test_util import RUN_DIR, SCENARIO_PATH, SOURCE_DIR, require_run, scratch_dir


class FunnelPlotExample(unittest.TestCase):
    def test_writes_the_png(self):
        require_run()
        png = os.path.join(scratch_dir("example"), "funnel_plot.png")
        script = os.path.join(SOURCE_DIR, "examples", "python", "funnel_plot.py")
        p = subprocess.run([sys.executable, script, RUN_DIR, "--scenario", SCENARIO_PATH, "--out", png, "--runs", "2"],
                           capture_output=True, text=True, timeout=300)
        self.assertEqual(p.returncode, 0, p.stderr)
        m = re.search(r"worst V (\S+) \(inside the funnel\)", p.stdout)
        self.assertIsNotNone(m, p.stdout)
        self.assertLessEqual(float(m.group(1)), 1.0)
        import matplotlib.image
        img = matplotlib.image.imread(png)
        self.assertEqual(img.shape[:2], (900, 1170))  # 13 x 10 in at 90 dpi
        self.assertGreater(img[:, :, :3].std(), 0.05)  # not blank


if __name__ == "__main__":
    unittest.main()
