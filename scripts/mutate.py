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

With --workers 2 (the default) a second worker runs in a copy of the tree under
<build-dir>/mutate-w1/ with its own build directory, so that two mutations compile and run at
once (a mutation's cost is mostly one single-threaded compile).  The copy's build reuses the
main build's objects through ccache when it is installed (CCACHE_BASEDIR is set to the
repository root, and the copy keeps the same relative layout).

Usage: scripts/mutate.sh [--build-dir build/release] [--only M01,M07] [--workers 2] [--jobs 2] [--timeout 300]
       scripts/mutate.py --check [--build-dir build/release]   (the list against the code; in ctest)
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# Every binary that holds label tests: the unmutated build, the label's baseline run and the
# final rebuild cover all of them (a binary left out keeps the last mutation's object and fails
# the next baseline).
TARGETS = ["funnel_tests", "verify_tests", "errormodel_tests", "camera_tests", "core_tests"]
# The test binaries whose label tests can see a change in a source folder (a stage library is
# linked into every binary, but only these hold certificate tests that exercise it).  Only
# those are rebuilt and run for a mutation there; the others are rebuilt at the end.
AFFECTED = {
    "src/camera/": ["camera_tests", "funnel_tests", "verify_tests"],
    "src/core/": ["core_tests", "errormodel_tests", "funnel_tests", "verify_tests"],
    "src/verify/": ["verify_tests", "funnel_tests"],  # funnel_tests proves funnels with verify's checks too
    "src/funnel/": ["funnel_tests", "verify_tests", "errormodel_tests"],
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
    # Paths below the root are hashed relative to the build directory, so the worker copy (same
    # layout one level down) hits the main build's ccache entries.
    env = dict(os.environ, CCACHE_BASEDIR=str(ROOT))
    with open(log, "a") as f:
        return subprocess.run(["cmake", "--build", str(build_dir), "-j", str(jobs), "--target", *targets],
                              stdout=f, stderr=subprocess.STDOUT, env=env).returncode == 0


def tracked_files():
    """The repository's files as git sees them (tracked and untracked-but-not-ignored)."""
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         check=True, capture_output=True).stdout
    return [f for f in out.decode().split("\0") if f and (ROOT / f).is_file()]


def sync_copy(dest):
    """Makes dest a copy of the working tree; files whose bytes are unchanged keep their mtime, so
    a second run rebuilds only what changed."""
    for rel in tracked_files():
        src, dst = ROOT / rel, dest / rel
        if dst.exists() and dst.read_bytes() == src.read_bytes():
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src, dst)


def configure_like(main_build, tree, build_dir, log):
    """Configures build_dir for tree with the main build's generator, build type and RCVS_ options
    (the library paths are found again)."""
    args = []
    for line in (main_build / "CMakeCache.txt").read_text().splitlines():
        name_type, eq, value = line.partition("=")
        if not eq:
            continue
        if name_type == "CMAKE_GENERATOR:INTERNAL":
            args += ["-G", value]
        elif name_type.startswith(("CMAKE_BUILD_TYPE:", "RCVS_")) and name_type.endswith((":BOOL", ":STRING")):
            args.append(f"-D{name_type}={value}")
    with open(log, "a") as f:
        return subprocess.run(["cmake", "-S", str(tree), "-B", str(build_dir), *args],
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


def apply_edits(m, text):
    """The mutated text, or (None, why) when a `find:` does not occur exactly once."""
    for find, repl in m["edits"]:
        if text.count(find) != 1:
            return None, f"`{find.strip()}` occurs {text.count(find)} times in {m['file']}"
        text = text.replace(find, repl)
    return text, ""


class Worker:
    """One source tree with its build directory; runs one mutation at a time."""

    def __init__(self, tree, build_dir, jobs, timeout):
        self.tree, self.build_dir, self.jobs, self.timeout = tree, build_dir, jobs, timeout
        self.build_dir.mkdir(parents=True, exist_ok=True)
        self.log = build_dir / "mutate.build.log"
        self.log.write_text("")
        self.restorer = Restorer(build_dir)
        self.groups = None
        self.error = None

    def prepare(self, label, main_build=None):
        """Builds the unmutated tree and lists the label's tests; a copy is first synced and, on
        its first use, configured like the main build."""
        if main_build is not None:
            sync_copy(self.tree)
            if not (self.build_dir / "CMakeCache.txt").exists() and \
                    not configure_like(main_build, self.tree, self.build_dir, self.log):
                self.error = f"the copy in {self.tree} does not configure (see {self.log})"
                return
        if not build(self.build_dir, self.jobs, self.log):
            self.error = f"the unmutated tree does not build (see {self.log})"
            return
        self.groups = label_tests(self.build_dir, label)

    def run(self, m):
        text, why = apply_edits(m, (self.tree / m["file"]).read_text())
        if text is None:
            return "invalid", why
        _, rounds = affected(m, self.groups)
        self.restorer.mutate(self.tree / m["file"], text)
        try:
            # Each round rebuilds only its own binaries: the kills: test's binary first.
            for tests_round in rounds:
                if not build(self.build_dir, self.jobs, self.log, [Path(b).name for b in tests_round]):
                    return "invalid", f"does not build (see {self.log})"
                failure = run_tests(tests_round, self.timeout)
                if failure:
                    return "killed", failure
            return "survived", "every test passed"
        finally:
            self.restorer.restore()


def check(muts, build_dir, label, list_name):
    """The list against the code, without building: every mutation names a file, a `kills:` test
    of the label and edits whose `find:` occurs exactly once and whose `replace:` changes it.  A
    mutation that no longer applies would only be reported `invalid` when the harness runs, so
    ctest runs this check (MutationList.EveryMutationAppliesAndNamesALabelTest)."""
    groups = label_tests(build_dir, label)
    names = {t for ts in groups.values() for t in ts}
    problems = []
    seen = set()
    for m in muts:
        where = f"{m['id']} ({list_name} line {m['line']})"
        if m["id"] in seen:
            problems.append(f"{where}: the id is used twice")
        seen.add(m["id"])
        if "file" not in m or not (ROOT / m["file"]).is_file():
            problems.append(f"{where}: file: {m.get('file', 'missing')} is not a file of the repository")
            continue
        if not m["edits"] or any(r is None for _, r in m["edits"]):
            problems.append(f"{where}: needs find:/replace: pairs")
            continue
        if any(f == r for f, r in m["edits"]):
            problems.append(f"{where}: a replace: equals its find:")
        text, why = apply_edits(m, (ROOT / m["file"]).read_text())
        if text is None:
            problems.append(f"{where}: {why}")
        kills = [k.strip() for k in m.get("kills", "").split(",") if k.strip()]
        if not kills:
            problems.append(f"{where}: kills: missing")
        # The harness rebuilds and runs only the binaries AFFECTED lists for the mutated folder: a
        # `kills:` test in another binary would run unmutated, and the mutation would "survive".
        targets = next((t for d, t in AFFECTED.items() if m["file"].startswith(d)), TARGETS)
        reachable = {t for b, ts in groups.items() if Path(b).name in targets for t in ts}
        for k in kills:
            if k not in names:
                problems.append(f"{where}: kills: {k} is not a test of the label {label}")
            elif k not in reachable:
                problems.append(f"{where}: kills: {k} is in none of the binaries rebuilt for {m['file']} "
                                f"({', '.join(targets)}; AFFECTED in scripts/mutate.py)")
    for p in problems:
        print(p)
    print(f"{len(muts)} mutations, {len(problems)} problems")
    return 1 if problems else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build-dir", default=str(ROOT / "build" / "release"))
    ap.add_argument("--mutations", default=str(ROOT / "scripts" / "mutations.txt"))
    ap.add_argument("--label", default="certificate")
    ap.add_argument("--only", default="", help="comma-separated mutation ids")
    ap.add_argument("--workers", type=int, default=2, help="source trees run at once (the first is the repository)")
    ap.add_argument("--jobs", type=int, default=2, help="build jobs in all, shared by the workers")
    ap.add_argument("--timeout", type=int, default=300, help="[s] per test binary")
    ap.add_argument("--check", action="store_true",
                    help="only check that every mutation applies and names a test of the label (no build)")
    args = ap.parse_args()
    build_dir = Path(args.build_dir).resolve()
    muts = parse_mutations(Path(args.mutations))
    if args.check:
        return check(muts, build_dir, args.label, os.path.relpath(Path(args.mutations).resolve(), ROOT))
    if args.only:
        keep = set(args.only.split(","))
        muts = [m for m in muts if m["id"] in keep]
    n_workers = max(1, min(args.workers, len(muts)))
    jobs = max(1, args.jobs // n_workers)
    workers = [Worker(ROOT, build_dir, jobs, args.timeout)]
    for w in range(1, n_workers):
        copy = build_dir / f"mutate-w{w}"
        workers.append(Worker(copy, copy / "build" / "release", jobs, args.timeout))

    def restore_all():
        for w in workers:
            w.restorer.restore()

    def on_signal(signum, _frame):
        restore_all()
        sys.exit(f"interrupted by signal {signum}; source restored")

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    clock = time.monotonic()
    # The copies sync and build while the repository's tree runs the unmutated label.
    preparers = [threading.Thread(target=w.prepare, args=(args.label, build_dir), daemon=True) for w in workers[1:]]
    for t in preparers:
        t.start()
    workers[0].prepare(args.label)
    if workers[0].error:
        sys.exit(workers[0].error)
    groups = workers[0].groups
    print(f"label {args.label}: {sum(len(v) for v in groups.values())} tests in {len(groups)} binaries")
    baseline = run_tests(groups, args.timeout)
    if baseline:
        sys.exit(f"the unmutated tree fails: {baseline}")
    for t in preparers:
        while t.is_alive():
            t.join(1.0)
    for w in workers[1:]:
        if w.error:
            print(f"worker in {w.tree} left out: {w.error}")
    workers = [w for w in workers if w.error is None]
    print(f"{len(workers)} worker(s), {jobs} build job(s) each; unmutated build and label run "
          f"{time.monotonic() - clock:.0f} s", flush=True)

    queue, results, lock = list(muts), {}, threading.Lock()

    def work(w):
        while True:
            with lock:
                if not queue:
                    return
                m = queue.pop(0)
            start = time.monotonic()
            try:
                status, detail = w.run(m)
            except Exception as e:  # a harness error is reported, not a kill
                status, detail = "invalid", f"harness error: {e}"
            seconds = time.monotonic() - start
            with lock:
                results[m["id"]] = (m, status, detail, seconds)
                print(f"{m['id']:4} {status:8} {seconds:5.0f} s  {m['file']}: {m['title']}\n      {detail}", flush=True)

    threads = [threading.Thread(target=work, args=(w,), daemon=True) for w in workers]
    try:
        for t in threads:
            t.start()
        for t in threads:
            while t.is_alive():
                t.join(1.0)  # a timed join lets SIGINT reach the handler
    finally:
        restore_all()
        build(build_dir, args.jobs, workers[0].log)  # leave the binaries of the unmutated tree
    ordered = [results[m["id"]] for m in muts if m["id"] in results]
    killed = sum(1 for _, s, _, _ in ordered if s == "killed")
    total = time.monotonic() - clock
    print(f"\nmutation score {killed}/{len(ordered)} killed "
          f"({100.0 * killed / max(1, len(ordered)):.0f} %), "
          f"{sum(1 for _, s, _, _ in ordered if s == 'survived')} survived, "
          f"{sum(1 for _, s, _, _ in ordered if s == 'invalid')} invalid; total {total / 60:.1f} min")
    for m, status, detail, _ in ordered:
        if status != "killed":
            print(f"  {m['id']} {status}: {detail}")
    return 0 if killed == len(ordered) == len(muts) else 1


if __name__ == "__main__":
    sys.exit(main())
