"""Shared paths and helpers of the Python tests (set by tests/python/CMakeLists.txt)."""

import os
import shutil
import subprocess

RUN_DIR = os.environ.get("RCVS_TEST_RUN", "")
SCENARIO_PATH = os.environ.get("RCVS_TEST_SCENARIO", "")
SCRATCH = os.environ.get("RCVS_TEST_SCRATCH", "")
RCVS_BINARY = os.environ.get("RCVS_BINARY", "")
GAIN_SCHEDULE_EXAMPLE = os.environ.get("RCVS_GAIN_SCHEDULE_EXAMPLE", "")
SOURCE_DIR = os.environ.get("RCVS_SOURCE_DIR", "")


def scratch_dir(name):
    """An empty directory of this test process (removed first if a previous run left it)."""
    d = os.path.join(SCRATCH, f"{name}_{os.getpid()}")
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(d)
    return d


def cli(*args):
    """Runs the rcvs binary; returns (exit status, stdout, stderr)."""
    p = subprocess.run([RCVS_BINARY, *args], capture_output=True, text=True, timeout=300)
    return p.returncode, p.stdout, p.stderr


def cli_message(status_wanted, prefix, *args):
    """The one-line message the CLI prints last on stderr, without its prefix."""
    status, _, err = cli(*args)
    assert status == status_wanted, f"rcvs {' '.join(args)}: exit {status}, stderr {err!r}"
    line = err.strip().splitlines()[-1]
    assert line.startswith(prefix), line
    return line[len(prefix):]


def cli_error_message(*args):
    """The message of bad input (exit status 2, "rcvs: error: ...")."""
    return cli_message(2, "rcvs: error: ", *args)


def cli_failure_message(*args):
    """The message of a failed run (exit status 1, "rcvs: failed: ...")."""
    return cli_message(1, "rcvs: failed: ", *args)


def require_run():
    """The run of the ctest fixture python_tiny_run (test_pipeline); a missing one is a failure."""
    if not os.path.exists(os.path.join(RUN_DIR, "funnel.json")):
        raise RuntimeError(f"{RUN_DIR}/funnel.json is missing: the fixture test python_pipeline makes it")
