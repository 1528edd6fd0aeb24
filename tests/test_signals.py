"""SIGINT, SIGTERM and SIGHUP: exit 128+n, no temporary files or folders
left, no worker left running, nothing renamed into place afterwards."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, SAMPLES

HUMANOID = SAMPLES / "humanoid" / "humanoid.json"

# under pytest-xdist (--dist loadgroup), the tests that start processes and wait for them run one
# at a time on one worker
pytestmark = pytest.mark.xdist_group("processes")


def start_fk(*args, cwd, stdin=subprocess.DEVNULL) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONWARNINGS", None)
    return subprocess.Popen([sys.executable, "-m", "fk_cli.main", *map(str, args)], cwd=cwd, env=env,
                            stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def wait_for(condition, timeout=30.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting"
        time.sleep(0.02)


def _processes():
    """(pid, the fields of /proc/PID/stat after its name: state, ppid, pgrp,
    session, ...) of every process still there."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                yield int(entry.name), (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue


def children_of(pid: int) -> list[int]:
    return [child for child, fields in _processes() if int(fields[1]) == pid]


def catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler for ``signum`` (its SigCgt mask)."""
    try:
        status = (Path("/proc") / str(pid) / "status").read_text()
    except OSError:
        return False
    mask = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
    return bool(mask >> (signum - 1) & 1)


def in_session(sid: int) -> list[int]:
    """The processes (not zombies) of session ``sid``: fk started in a session
    of its own, all of its processes (fk calls no setsid)."""
    return [pid for pid, fields in _processes() if int(fields[3]) == sid and fields[0] != "Z"]


def alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_during_a_streamed_write_leaves_no_temporary_file(tmp_path, signum):
    proc = start_fk("pose", HUMANOID, "-a", "-", "-o", tmp_path / "out.csv", cwd=tmp_path, stdin=subprocess.PIPE)
    proc.stdin.write(b"root.0\n1\n2\n")
    proc.stdin.flush()
    wait_for(lambda: any(p.name.endswith(".tmp") for p in tmp_path.iterdir()))   # writing has begun
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signum
    assert err.decode().splitlines() == [f"fk: interrupted ({signal.Signals(signum).name})"]
    assert os.listdir(tmp_path) == []


def long_angles(path: Path) -> Path:
    """60,000 frames of the humanoid's root: tables of 1.44 million rows, a
    while to write. A CSV angle set, read in bulk (fk's JSON reader takes a
    frame at a time: 1 s of the 1.3 s a file took, in every task)."""
    path.write_text("frame,root.0,root.1,root.2,root.3,root.4,root.5\n"
                    + "".join(f"{i},{i % 360},0,0,0,0,0\n" for i in range(60_000)))
    return path


def slow_inputs(folder: Path, count: int) -> list[Path]:
    """Hierarchies whose tables take a while: each with a long angle set."""
    doc = json.loads(HUMANOID.read_text())
    long_angles(folder / "long.angles.csv")
    paths = []
    for k in range(count):
        path = folder / f"h{k}.json"
        path.write_text(json.dumps(doc))
        paths.append(path)
    return paths


def test_sigterm_to_a_batch_stops_its_workers_and_renames_nothing_afterwards(tmp_path):
    inputs = slow_inputs(tmp_path, 6)
    out = tmp_path / "out"
    proc = start_fk("pose", *inputs, "-a", tmp_path / "long.angles.csv", "--jobs", "2",
                    "-o", out / "{stem}.csv", "-q", cwd=tmp_path)
    wait_for(lambda: len(children_of(proc.pid)) >= 2)
    workers = children_of(proc.pid)
    wait_for(lambda: out.is_dir() and any(p.name.endswith(".tmp") for p in out.iterdir()), timeout=60)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err.decode()
    assert "fk: interrupted (SIGTERM)" in err.decode()
    assert not any(alive(pid) for pid in workers)
    def listing():      # the folder itself is gone when no file was finished: it was made for them
        return sorted(p.name for p in out.iterdir()) if out.exists() else []

    finished = listing()
    assert not any(name.endswith(".tmp") or name.startswith(".") for name in finished)
    # nothing renamed into place later: the folder looked at until no process of fk's is left
    # to rename anything (not a fixed second's sleep)
    deadline = time.monotonic() + 20
    while True:
        assert listing() == finished
        if not in_session(proc.pid):
            break
        assert time.monotonic() < deadline, f"fk's processes {in_session(proc.pid)} still running"
        time.sleep(0.02)
    assert listing() == finished


def test_sigterm_to_fk_check_removes_its_temporary_folder(tmp_path):
    slow_inputs(tmp_path, 1)
    (tmp_path / "h0.expected.csv").write_text("frame,joint,x,y,z\n")
    (tmp_path / "suite.toml").write_text(
        '[[case]]\ncommand = "pose"\ninput = "h0.json"\nargs = ["-a", "long.angles.csv"]\n'
        'expected = "h0.expected.csv"\n')
    env_tmp = tmp_path / "tmp"
    env_tmp.mkdir()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(env_tmp)}
    proc = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "check", "suite.toml"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    # the case's table is being written inside check's temporary folder
    wait_for(lambda: any(f.name.endswith(".tmp") for d in env_tmp.iterdir() for f in d.iterdir()))
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err.decode()
    assert list(env_tmp.iterdir()) == []
    assert (tmp_path / "h0.expected.csv").read_text() == "frame,joint,x,y,z\n"


def test_a_signal_while_usd_is_imported_still_stops_fk(tmp_path):
    """pxr's start-up catches exceptions raised inside it: a signal that lands
    during the import must still end fk with 128+n and leave nothing (the
    handler waits for the import to finish). Signals at several moments of
    the start-up; each run either stops cleanly or had already finished."""
    cesium = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    stopped = 0
    for k, delay in enumerate((0.0, 0.03, 0.06, 0.1, 0.15)):
        out = tmp_path / f"run{k}"
        out.mkdir()
        proc = start_fk("convert", cesium, "--fps", "240", "-o", out / "x.usdz", cwd=out)
        wait_for(lambda: catches(proc.pid, signal.SIGTERM))     # fk's handlers are in place
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        if proc.returncode == 0:
            assert (out / "x.usdz").stat().st_size > 0
            continue
        stopped += 1
        assert proc.returncode == 128 + signal.SIGTERM, err.decode()
        assert err.decode().splitlines() == ["fk: interrupted (SIGTERM)"]
        assert [p.name for p in out.iterdir()] in ([], ["x.usdz"])    # complete, if renamed at all
    assert stopped >= 3


def test_a_worker_that_dies_fails_its_file_and_the_batch_goes_on(tmp_path):
    """A worker killed outright (as the OOM killer does) fails the file it was
    running, its half-written file is removed, and the other files are
    written by a new worker."""
    # the first two files, one on each worker, are slow: h0 (24 rows a frame, its worker killed as it
    # writes it) and h1 (the first 6 joints: long enough to keep its worker busy once the other has
    # died, a quarter of the rows it took when the whole wait was its 1.44 million); the two after
    # them have the root joint alone (1 row a frame): a new worker runs them, quickly
    inputs = slow_inputs(tmp_path, 4)
    doc = json.loads(HUMANOID.read_text())
    for path, joints in ((inputs[1], doc["joints"][:6]), (inputs[2], doc["joints"][:1]), (inputs[3], doc["joints"][:1])):
        path.write_text(json.dumps({**doc, "joints": joints}))
    out = tmp_path / "out"
    proc = start_fk("pose", *inputs, "-a", tmp_path / "long.angles.csv", "--jobs", "2",
                    "-o", out / "{stem}.csv", "-q", cwd=tmp_path)
    # h0's temporary file: .h0.csv.PID.HEX.tmp, written by the worker to kill
    wait_for(lambda: out.is_dir() and any(p.name.startswith(".h0.csv.") for p in out.iterdir()), timeout=60)
    victim = int(next(p.name for p in out.iterdir() if p.name.startswith(".h0.csv.")).split(".")[-3])
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    lines = err.decode().splitlines()
    assert proc.returncode == 2, err.decode()
    assert any("the worker running it died (killed by SIGKILL)" in line for line in lines)
    assert lines[-1] == "fk: 1 of 4 files failed"
    assert sorted(p.name for p in out.iterdir()) == ["h1.csv", "h2.csv", "h3.csv"]
