"""The test suite's time (issue 15, item 7): this tree's suite against an
earlier revision's, run in turn in each round on the same machine.

    .venv/bin/python bench/suite.py --against REV [--rounds N]

REV's tree is checked out in a temporary git worktree and its tests run with
this tree's virtual environment (linked as its ``.venv``), REV's own
``fkcore`` and ``fk_cli`` first on the path (as its editable install would
have them), each suite as its
``pytest`` command runs it (its own pytest settings: serial or parallel).
Prints each suite's wall time and CPU time (user + system, of pytest and
every process it started) as a median (min-max) over the rounds, and the
ratio of REV's to this tree's per round. This tree's suite must pass (a
time of a broken suite says nothing); REV's failed tests are listed and the
run goes on, as long as pytest ran them (an old tree's tests may fail in
today's environment: its memory bounds were set for the packages of then).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from timing import speedup, spread  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def run_suite(tree: Path, env: dict, must_pass: bool) -> tuple[float, float, str]:
    """(wall seconds, CPU seconds, pytest's last line) of one run of the
    suite in ``tree``; the tests that failed are printed, and end the run
    when ``must_pass``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"], cwd=tree, env=env,
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    last = (proc.stdout.strip().splitlines() or [""])[-1]
    if proc.returncode != 0:
        failed = [line for line in proc.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
        print("\n".join([f"bench/suite.py: the suite in {tree} failed ({last})", *failed]), file=sys.stderr)
        if must_pass or not failed:
            sys.exit(1)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, last


def checked_out(rev: str, folder: Path) -> Path:
    """REV in a detached worktree under ``folder``, its ``cli/`` reachable
    as ``fk_cli`` (the name it installs under)."""
    tree = folder / "tree"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--quiet", "--detach", str(tree), rev], check=True)
    (tree / "fk_cli").symlink_to("cli")
    if (ROOT / ".venv").is_dir():              # where its tests look for the npm validator and dask
        (tree / ".venv").symlink_to(ROOT / ".venv")
    return tree


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", required=True, metavar="REV", help="the git revision whose suite is the baseline")
    parser.add_argument("--rounds", type=int, default=2, help="rounds, each running both suites (default 2)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="fk-bench-suite-") as tmp:
        base = checked_out(args.against, Path(tmp))
        try:
            trees = {"this tree": (ROOT, dict(os.environ)),
                     args.against: (base, {**os.environ, "PYTHONPATH": str(base)})}
            times = {name: ([], []) for name in trees}
            for k in range(args.rounds):
                for name, (tree, env) in trees.items():
                    wall, cpu, last = run_suite(tree, env, must_pass=tree == ROOT)
                    times[name][0].append(wall)
                    times[name][1].append(cpu)
                    print(f"round {k + 1}, {name}: {wall:.1f} s wall, {cpu:.1f} s CPU ({last})", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
    (walls, cpus), (base_walls, base_cpus) = times["this tree"], times[args.against]
    print(f"\nthe test suite on {os.cpu_count()} cores, median (min-max) over {args.rounds} rounds:")
    print(f"  {args.against}: {spread(base_walls)} s wall, {spread(base_cpus)} s CPU")
    print(f"  this tree: {spread(walls)} s wall, {spread(cpus)} s CPU")
    print(f"  this tree {speedup(walls, base_walls)} as fast in wall time, {speedup(cpus, base_cpus)} in CPU time")


if __name__ == "__main__":
    main()
