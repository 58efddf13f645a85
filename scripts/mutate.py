#!/usr/bin/env python3
"""Mutation harness of the certificate path (docs/verify.md § How the verifier itself is tested).

For each mutation of scripts/mutations.txt: apply it to its source file, rebuild the test
binaries it can reach, run its `kills:` tests, then (if they all pass) the other tests of the
ctest label `certificate` in those binaries (grouped per binary, one process each, stopping at
the first failure), restore the file, and report the mutation killed (a test
failed), survived (all passed) or invalid (it did not apply or did not build).  The original
bytes of a mutated file are written back in a `finally`, on SIGINT/SIGTERM, and — if a run was
killed hard — from the backup in the build directory at the next start, so the tree is never
left mutated.  Not part of ctest.

Usage: scripts/mutate.sh [--build-dir build/release] [--only M01,M07] [--jobs 2] [--timeout 300]
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGETS = ["funnel_tests", "verify_tests", "errormodel_tests"]
# The test binaries whose label tests can see a change in a source folder (a stage library is
# linked into every binary, but only these hold certificate tests that exercise it).  Only
# those are rebuilt and run for a mutation there; the others are rebuilt at the end.
AFFECTED = {
    "src/verify/": ["verify_tests"],
    "src/funnel/": ["funnel_tests", "verify_tests"],
    "src/errormodel/": ["errormodel_tests", "funnel_tests"],
}


def parse_mutations(path):
    """Blocks: `## ID title`, then `file:`, `kills:` and one or more `find:`/`replace:` pairs."""
    muts, cur = [], None
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.startswith("## "):
            ident, _, title = line[3:].partition(" ")
            cur = {"id": ident, "title": title.strip(), "edits": [], "line": n}
            muts.append(cur)
        elif cur is None or not line.strip() or line.startswith("#"):
            continue
        elif line.startswith("file: "):
            cur["file"] = line[6:].strip()
        elif line.startswith("kills: "):
            cur["kills"] = line[7:].strip()
        elif line.startswith("find: "):
            cur["edits"].append([line[6:].replace("\\n", "\n"), None])
        elif line.startswith("replace: "):
            cur["edits"][-1][1] = line[9:].replace("\\n", "\n")
        else:
            sys.exit(f"{path}:{n}: unexpected line: {line}")
    for m in muts:
        if "file" not in m or not m["edits"] or any(r is None for _, r in m["edits"]):
            sys.exit(f"{path}:{m['line']}: mutation {m['id']} needs file:, find: and replace:")
    return muts


class Restorer:
    """Keeps the original bytes of the mutated file (in memory and in a backup file)."""

    def __init__(self, backup_dir):
        self.backup = backup_dir / "mutate.backup.json"
        self.path, self.text = None, None
        if self.backup.exists():  # a previous run died between mutate and restore
            saved = json.loads(self.backup.read_text())
            Path(saved["path"]).write_text(saved["text"])
            print(f"restored {saved['path']} from {self.backup} (left by an interrupted run)")
            self.backup.unlink()

    def mutate(self, path, text):
        self.path, self.text = path, path.read_text()
        self.backup.write_text(json.dumps({"path": str(path), "text": self.text}))
        path.write_text(text)

    def restore(self):
        if self.path is not None:
            self.path.write_text(self.text)
            self.path, self.text = None, None
        if self.backup.exists():
            self.backup.unlink()


def label_tests(build_dir, label):
    """{binary: [test names]} of the ctest label, from ctest's own listing."""
    out = subprocess.run(["ctest", "--test-dir", str(build_dir), "-L", label, "--show-only=json-v1"],
                         check=True, capture_output=True, text=True).stdout
    groups = {}
    for t in json.loads(out)["tests"]:
        cmd = t["command"]
        groups.setdefault(cmd[0], []).append(t["name"])
    return groups


def run_tests(groups, timeout):
    """None if every test passed, else the first failing binary and the failed test names."""
    for binary, names in groups.items():
        try:
            r = subprocess.run([binary, "--gtest_filter=" + ":".join(names), "--gtest_brief=1"],
                               capture_output=True, text=True, timeout=timeout, cwd=Path(binary).parent)
        except subprocess.TimeoutExpired:
            return f"{Path(binary).name}: timed out after {timeout} s"
        if r.returncode != 0:
            failed = [ln.split("]", 1)[1].split("(")[0].strip() for ln in r.stdout.splitlines()
                      if ln.startswith("[  FAILED  ]") and "(" in ln]
            return f"{Path(binary).name}: " + (", ".join(sorted(set(failed))) or f"exit {r.returncode}")
    return None


def build(build_dir, jobs, log, targets=TARGETS):
    with open(log, "a") as f:
        return subprocess.run(["cmake", "--build", str(build_dir), "-j", str(jobs), "--target", *targets],
                              stdout=f, stderr=subprocess.STDOUT).returncode == 0


def affected(mutation, groups):
    """The label's tests in the binaries a mutation can reach, as a list of {binary: tests} rounds:
    first the mutation's `kills:` tests alone (most mutations die there, in seconds), then the
    rest of the label in those binaries."""
    targets = next((t for d, t in AFFECTED.items() if mutation["file"].startswith(d)), TARGETS)
    chosen = {b: n for b, n in groups.items() if Path(b).name in targets}
    kills = {k.strip() for k in mutation.get("kills", "").split(",") if k.strip()}
    first = {b: [t for t in n if t in kills] for b, n in chosen.items()}
    rest = {b: [t for t in n if t not in kills] for b, n in chosen.items()}
    rounds = [{b: n for b, n in first.items() if n}, {b: n for b, n in rest.items() if n}]
    return targets, [r for r in rounds if r]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(ROOT / "build" / "release"))
    ap.add_argument("--mutations", default=str(ROOT / "scripts" / "mutations.txt"))
    ap.add_argument("--label", default="certificate")
    ap.add_argument("--only", default="", help="comma-separated mutation ids")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=int, default=300, help="[s] per test binary")
    args = ap.parse_args()
    build_dir = Path(args.build_dir).resolve()
    muts = parse_mutations(Path(args.mutations))
    if args.only:
        keep = set(args.only.split(","))
        muts = [m for m in muts if m["id"] in keep]
    log = build_dir / "mutate.build.log"
    log.write_text("")
    restorer = Restorer(build_dir)

    def on_signal(signum, _frame):
        restorer.restore()
        sys.exit(f"interrupted by signal {signum}; source restored")

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    clock = time.monotonic()
    if not build(build_dir, args.jobs, log):
        sys.exit(f"the unmutated tree does not build (see {log})")
    groups = label_tests(build_dir, args.label)
    print(f"label {args.label}: {sum(len(v) for v in groups.values())} tests in {len(groups)} binaries")
    baseline = run_tests(groups, args.timeout)
    if baseline:
        sys.exit(f"the unmutated tree fails: {baseline}")
    results = []
    try:
        for m in muts:
            start = time.monotonic()
            path = ROOT / m["file"]
            text = path.read_text()
            status, detail = None, ""
            for find, repl in m["edits"]:
                if text.count(find) != 1:
                    status, detail = "invalid", f"`{find.strip()}` occurs {text.count(find)} times in {m['file']}"
                    break
                text = text.replace(find, repl)
            if status is None:
                targets, tests = affected(m, groups)
                restorer.mutate(path, text)
                try:
                    # Each round rebuilds only its own binaries: the kills: test's binary first.
                    failure, built = None, True
                    for tests_round in tests:
                        if failure or not built:
                            break
                        built = build(build_dir, args.jobs, log, [Path(b).name for b in tests_round])
                        if built:
                            failure = run_tests(tests_round, args.timeout)
                    if not built:
                        status, detail = "invalid", f"does not build (see {log})"
                    else:
                        status, detail = ("killed", failure) if failure else ("survived", "every test passed")
                finally:
                    restorer.restore()
            seconds = time.monotonic() - start
            results.append((m, status, detail, seconds))
            print(f"{m['id']:4} {status:8} {seconds:5.0f} s  {m['file']}: {m['title']}\n      {detail}", flush=True)
    finally:
        restorer.restore()
        build(build_dir, args.jobs, log)  # leave the binaries of the unmutated tree
    killed = sum(1 for _, s, _, _ in results if s == "killed")
    total = time.monotonic() - clock
    print(f"\nmutation score {killed}/{len(results)} killed "
          f"({100.0 * killed / max(1, len(results)):.0f} %), "
          f"{sum(1 for _, s, _, _ in results if s == 'survived')} survived, "
          f"{sum(1 for _, s, _, _ in results if s == 'invalid')} invalid; total {total / 60:.1f} min")
    return 0 if killed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
