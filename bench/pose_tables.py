"""fk pose CSV -> CSV on a long humanoid angle set, beside polars.

fk's library path of ``fk pose HUMANOID -a angles.csv -o table.csv``
(``read_angles``, then ``write_posed``: ``forward`` a block of frames at a
time, the rows of every block written by one bulk writer; also ``forward``
and ``write_table`` of all frames at once, for the breakdown) against
polars reading the
same angle set (``read_csv``) and writing the same rows (a frame, joint, x,
y, z DataFrame of fk's positions, ``write_csv``: the same bytes), each run
once per round, in turn. With ``against``, a git revision, that
revision's fkcore runs the same stages in a process of its own, in the same
rounds (before/after: read_angles + write_posed, as here).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
HUMANOID = ROOT / "samples" / "humanoid" / "humanoid.json"

# One pass of the library path, timed stage by stage, for each line on stdin:
# run by another revision's fkcore (argv: its folder, the angle set, OUT).
_OTHER_REVISION = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
import fkcore
from fkcore.poses import read_angles
from fkcore.tables import TableSpec, write_posed, write_table
skeleton = fkcore.load(sys.argv[2]).skeleton
for _ in sys.stdin:
    t0 = time.perf_counter()
    poses = read_angles(sys.argv[3], skeleton)
    t1 = time.perf_counter()
    world = fkcore.forward(skeleton, poses)
    t2 = time.perf_counter()
    with open(sys.argv[4], "wb") as out:
        write_table(out, skeleton, world, TableSpec())
    t3 = time.perf_counter()
    del world
    t4 = time.perf_counter()
    with open(sys.argv[4], "wb") as out:
        write_posed(out, skeleton, poses, TableSpec())
    t5 = time.perf_counter()
    print(json.dumps([t1 - t0, t2 - t1, t3 - t2, t5 - t4]), flush=True)
"""


def humanoid_angle_set(path: Path, skeleton, n_frames: int, seed: int = 0) -> None:
    """A wide CSV angle set of ``n_frames`` frames, every value of the
    humanoid, random within its limits, three decimals (a mocap export)."""
    rng = np.random.default_rng(seed)
    values = rng.uniform(-30, 30, (n_frames, skeleton.n_values))
    values[:, ~skeleton.value_is_angle] /= 300.0                  # translations: +-0.1
    values = np.round(np.clip(values, *np.degrees(skeleton.limits.T)), 3)  # the humanoid limits angles only
    with open(path, "w") as out:
        out.write(",".join(["frame", *skeleton.value_labels()]) + "\n")
        for f, row in enumerate(values.tolist()):
            out.write(f"{f}," + ",".join(map(repr, row)) + "\n")


def bench_pose_tables(n_frames: int, repeats: int, against: str | None = None) -> None:
    import polars as pl

    import fkcore
    from fkcore.poses import read_angles
    from fkcore.tables import TableSpec, write_posed, write_table

    skeleton = fkcore.load(HUMANOID).skeleton
    rows = n_frames * skeleton.n_joints
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        angles, ours_out, polars_out, other_out, posed_out = (
            folder / n for n in ("a.csv", "fk.csv", "pl.csv", "before.csv", "posed.csv"))
        humanoid_angle_set(angles, skeleton, n_frames)
        positions = fkcore.forward(skeleton, read_angles(angles, skeleton))[..., 3, :3].reshape(-1, 3)
        names = pl.Series("joint", skeleton.names * n_frames)
        state = {}

        def fk_read():
            state["poses"] = read_angles(angles, skeleton)

        def fk_forward():
            state["world"] = fkcore.forward(skeleton, state["poses"])

        def fk_write():
            with open(ours_out, "wb") as out:
                write_table(out, skeleton, state["world"], TableSpec())

        def fk_pose_write():
            with open(posed_out, "wb") as out:
                write_posed(out, skeleton, state["poses"], TableSpec())

        def polars_read():
            pl.read_csv(angles)

        def polars_write():
            pl.DataFrame({"frame": np.repeat(np.arange(n_frames), skeleton.n_joints), "joint": names,
                          "x": positions[:, 0], "y": positions[:, 1], "z": positions[:, 2]}).write_csv(polars_out)

        stages = [fk_read, fk_forward, fk_write, polars_read, polars_write, fk_pose_write]
        other = _other_revision(against, folder, angles, other_out) if against else None
        try:
            times = _in_turn(stages, repeats, other)
        finally:
            if other is not None:
                other.stdin.close()
                other.wait()
        same = ours_out.read_bytes() == polars_out.read_bytes() == posed_out.read_bytes()
        same_before = other is None or ours_out.read_bytes() == other_out.read_bytes()
    fk_total = [a + b for a, b in zip(times[0], times[5])]          # as fk pose -o FILE runs
    at_once = [a + b + c for a, b, c in zip(*times[:3])]
    polars_total = [a + b for a, b in zip(*times[3:5])]
    print(f"\nfk pose CSV -> CSV, humanoid, {n_frames:,} frames ({rows:,} rows), beside polars, "
          f"in turn over {repeats} rounds, median (min-max):")
    print(f"  fk:     read_angles {_spread(times[0])}, write_posed {_spread(times[5])}; "
          f"total {_spread(fk_total)} ({rows / statistics.median(fk_total) / 1e6:.2f} M rows/s)")
    print(f"          all frames at once: forward {_spread(times[1])}, write_table {_spread(times[2])}; "
          f"total {_spread(at_once)}")
    print(f"  polars: read_csv {_spread(times[3])}, rows + write_csv {_spread(times[4])}; total {_spread(polars_total)}"
          f"; the same bytes: {'yes' if same else 'NO'}")
    print(f"  fk / polars time: total {_ratio(fk_total, polars_total)}, reading {_ratio(times[0], times[3])}, "
          f"writing {_ratio(times[2], times[4])}")
    import report
    from timing import speedup, spread

    report.add(f"`fk pose` CSV -> CSV, humanoid, {n_frames:,} frames ({rows:,} rows): read, forward, write",
               spread(fk_total, 1, 2) + " s", "polars read_csv, rows, write_csv " + spread(polars_total, 1, 2) + " s",
               speedup(polars_total, fk_total) + " its time", "within 2x its time (aim: par)")
    report.add("... reading the angle set", spread(times[0], 1, 2) + " s", "polars read_csv "
               + spread(times[3], 1, 2) + " s", speedup(times[3], times[0]) + " its time", "")
    report.add("... posing and writing the joint table", spread(times[5], 1, 2) + " s",
               "polars building the rows and write_csv (the same bytes) " + spread(times[4], 1, 2) + " s",
               speedup(times[4], times[5]) + " its time", "")
    if other is not None:
        before_total = [a + b for a, b in zip(times[6], times[9])]
        print(f"  before ({against}): read_angles {_spread(times[6])}, write_posed {_spread(times[9])}; total "
              f"{_spread(before_total)}; all frames at once: forward {_spread(times[7])}, write_table "
              f"{_spread(times[8])}; the same bytes: {'yes' if same_before else 'NO'}")
        print(f"  before / now time: total {_ratio(before_total, fk_total)}, reading {_ratio(times[6], times[0])}, "
              f"posing and writing {_ratio(times[9], times[5])}")
        print(f"  before / polars time: total {_ratio(before_total, polars_total)}")


def _other_revision(revision: str, folder: Path, angles: Path, out: Path) -> subprocess.Popen:
    """A process running ``revision``'s fkcore, one pass per line it is sent."""
    tree = folder / "before"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "fkcore"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return subprocess.Popen([sys.executable, "-c", _OTHER_REVISION, str(tree), str(HUMANOID), str(angles), str(out)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _in_turn(stages, repeats: int, other=None) -> list[list[float]]:
    """Each round: every stage once, in order (then the other revision's
    four stages); after one warm-up round. Times per stage, per round."""
    times = [[] for _ in range(len(stages) + (4 if other else 0))]
    for round_ in range(repeats + 1):
        record = []
        for stage in stages:
            t0 = time.perf_counter()
            stage()
            record.append(time.perf_counter() - t0)
        if other is not None:
            other.stdin.write("\n")
            other.stdin.flush()
            record += json.loads(other.stdout.readline())
        if round_:
            for column, t in zip(times, record):
                column.append(t)
    return times


def _spread(values: list[float]) -> str:
    return f"{statistics.median(values):.3f} s ({min(values):.3f}-{max(values):.3f})"


def _ratio(a: list[float], b: list[float]) -> str:
    """Median of the per-round ratios a/b, with their min-max."""
    ratios = [x / y for x, y in zip(a, b)]
    return f"{statistics.median(ratios):.2f}x ({min(ratios):.2f}-{max(ratios):.2f})"
