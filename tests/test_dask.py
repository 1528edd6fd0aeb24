"""Batches on Dask (--executor dask): a real scheduler and two workers, each a
process of its own on loopback, started here and always shut down; the same
bytes, reports and exit codes as a local batch."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, SAMPLES, run_fk, run_fk_subprocess

ARM = SAMPLES / "arm4" / "arm4.json"
PLANAR = SAMPLES / "planar2" / "planar2.json"
HUMANOID = SAMPLES / "humanoid" / "humanoid.json"
DASK = Path(sys.executable).parent / "dask"

# under pytest-xdist (--dist loadgroup), the tests that start processes and wait for them run one
# at a time on one worker; this module's cluster is started once
pytestmark = pytest.mark.xdist_group("processes")


def _environment() -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONWARNINGS", None)
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    return env


def _wait_for(condition, timeout=60.0, what="") -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _groups_alive(groups: list[int]) -> list[str]:
    """Processes (pid and command) still in the given process groups (ps)."""
    listing = subprocess.run(["ps", "-eo", "pid=,pgid=,stat=,args="], capture_output=True, text=True).stdout
    found = []
    for line in listing.splitlines():
        pid, pgid, stat, *args = line.split(None, 3)
        if int(pgid) in groups and not stat.startswith("Z"):
            found.append(f"{pid} {' '.join(args)}")
    return found


# The cluster's processes are killed when the test process ends, however it ends: a run killed
# outright (a CI timeout, kill -9) skips Cluster.stop, and its scheduler and workers, each in a
# session of its own, would wait on loopback for ever (Linux's PR_SET_PDEATHSIG, kept across the
# exec; argv: the parent's pid, the program and its arguments).
_ENDS_WITH_ITS_PARENT = """
import ctypes, os, signal, sys
if ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL) != 0:
    sys.exit(f"prctl(PR_SET_PDEATHSIG): {os.strerror(ctypes.get_errno())}")
if os.getppid() != int(sys.argv[1]):
    sys.exit("the test process ended before its cluster started")
os.execv(sys.argv[2], sys.argv[2:])
"""


class Cluster:
    def __init__(self, folder: Path):
        self.folder = folder
        self.procs: list[subprocess.Popen] = []
        self.address = ""

    def _start(self, *args, log: str) -> subprocess.Popen:
        out = open(self.folder / log, "wb")
        # without Dask's statistical profiler (it samples the worker's threads every 10 ms: two thirds
        # of an idle worker's CPU, some 2 s over this module), and with its event loop's watchdog tick
        # (20 ms) and its system monitor (psutil's figures for the dashboard, 0.5 s) slowed down: the
        # idle scheduler then took 0.04 s of CPU in 10 s instead of 0.37 s, a worker 0.11 s instead of
        # 0.26 s. Diagnostic tools only; tasks, heartbeats and timeouts as Dask has them
        env = {**_environment(), "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False",
               "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s",
               "DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL": "5s"}
        proc = subprocess.Popen([sys.executable, "-c", _ENDS_WITH_ITS_PARENT, str(os.getpid()), str(DASK), *args],
                                stdout=out, stderr=subprocess.STDOUT, env=env, cwd=self.folder,
                                start_new_session=True)
        out.close()
        self.procs.append(proc)
        return proc

    def start(self) -> "Cluster":
        file = self.folder / "scheduler.json"
        self._start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--no-show",
                    "--scheduler-file", str(file), log="scheduler.log")
        _wait_for(lambda: file.exists() and file.stat().st_size > 0, what="the scheduler")
        _wait_for(lambda: "address" in _read_json(file), what="the scheduler's address")
        self.address = _read_json(file)["address"]
        for k in range(2):
            self._start("worker", self.address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                        "--host", "127.0.0.1", "--local-directory", str(self.folder / f"w{k}"),
                        log=f"worker{k}.log")
        _wait_for(lambda: sum("Registered to" in (self.folder / f"worker{k}.log").read_text(errors="replace")
                              for k in range(2)) == 2, what="two workers")
        return self

    def stop(self) -> None:
        # the workers, then the scheduler once they have ended: a worker that ran fk's tasks has a
        # client (distributed.get_client), which, the scheduler gone first, tried to reconnect
        # and held its worker's exit for the 20 s below (1 stop in 3)
        for group in (self.procs[1:], self.procs[:1]):
            for proc in group:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGTERM)
            for proc in group:
                try:
                    proc.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait(timeout=10)
        groups = [proc.pid for proc in self.procs]
        _wait_for(lambda: not _groups_alive(groups), timeout=20, what="the cluster's processes to end")


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two one-thread workers on loopback, for this module."""
    made = Cluster(tmp_path_factory.mktemp("dask-cluster"))
    try:
        yield made.start()
    finally:
        made.stop()
        assert not _groups_alive([proc.pid for proc in made.procs])


@pytest.fixture
def inputs(tmp_path):
    """Three hierarchies (absolute paths), the second one broken."""
    folder = tmp_path / "in"
    folder.mkdir()
    paths = []
    for name, source in (("arm", ARM), ("broken", None), ("planar", PLANAR)):
        path = folder / f"{name}.json"
        path.write_bytes(source.read_bytes() if source else b'{"version": 1, "joints": [')
        paths.append(path)
    return paths


def test_a_batch_on_a_remote_cluster_is_the_same_bytes_as_jobs_1(cluster, inputs, tmp_path):
    local = run_fk("pose", *inputs, "--jobs", "1", "--columns", "quat")
    remote = run_fk_subprocess("pose", *inputs, "--executor", "dask", "--scheduler", cluster.address,
                               "--columns", "quat")
    assert local.returncode == remote.returncode == 2
    assert remote.stdout == local.stdout and b"planar" in remote.stdout
    assert remote.stderr == local.stderr
    lines = remote.stderr.decode().splitlines()
    assert lines[0].startswith(f"fk: error: {inputs[1]}: ") and lines[-1] == "fk: 1 of 3 files failed"


def test_every_good_file_is_written_by_the_workers(cluster, inputs, tmp_path):
    local, remote = tmp_path / "local", tmp_path / "remote"
    one = run_fk("pose", *inputs, "-o", f"{local}/", "--format", "tsv")
    many = run_fk_subprocess("pose", *inputs, "--executor", "dask", "--scheduler", cluster.address,
                             "-o", f"{remote}/", "--format", "tsv")
    assert one.returncode == many.returncode == 2
    assert sorted(p.name for p in remote.iterdir()) == ["arm.csv", "planar.csv"]
    for name in ("arm.csv", "planar.csv"):
        assert (remote / name).read_bytes() == (local / name).read_bytes()
    assert many.stderr.decode().splitlines()[-1] == "fk: 1 of 3 files failed"


def test_the_scheduler_can_come_from_the_environment(cluster, inputs, tmp_path):
    done = run_fk_subprocess("pose", inputs[0], inputs[2], "--executor", "dask",
                             env={"DASK_SCHEDULER_ADDRESS": cluster.address})
    assert done.returncode == 0, done.stderr.decode()
    assert done.stdout == run_fk("pose", inputs[0], inputs[2]).stdout


def test_limits_travel_with_the_task(cluster, inputs):
    done = run_fk_subprocess("pose", inputs[0], inputs[2], "--executor", "dask", "--scheduler", cluster.address,
                             "--max-input-mib", "1", "--max-frames", "1", "-a", SAMPLES / "arm4" / "arm4.angles.json")
    local = run_fk("pose", inputs[0], inputs[2], "--jobs", "1", "--max-frames", "1",
                   "-a", SAMPLES / "arm4" / "arm4.angles.json")
    assert (done.returncode, done.stdout, done.stderr) == (local.returncode, local.stdout, local.stderr)


def test_a_remote_cluster_refuses_relative_paths_before_any_work(inputs, tmp_path):
    relative = run_fk("pose", *inputs, "--executor", "dask", "--scheduler", "tcp://127.0.0.1:1",
                      "-o", "out/", cwd=tmp_path)
    assert relative.returncode == 2
    assert relative.stderr.decode().splitlines() == [
        "fk: error: out/: a remote Dask cluster's workers need an absolute output path "
        "(on a file system they all reach)"]
    named = run_fk("pose", "in/arm.json", "--executor", "dask", cwd=tmp_path,
                   env={"DASK_SCHEDULER_ADDRESS": "tcp://127.0.0.1:1"})
    assert named.returncode == 2 and b"in/arm.json: a remote Dask cluster's workers need absolute" in named.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_what_cannot_reach_the_workers_is_refused(inputs, tmp_path):
    stdin = run_fk("pose", "-", "--executor", "dask", stdin=ARM.read_bytes())
    assert stdin.returncode == 2 and stdin.stderr.decode().splitlines() == [
        "fk: error: -: stdin cannot reach Dask workers: give the angle set or hierarchy as a file"]
    angles = run_fk("pose", ARM, "-a", "-", "--executor", "dask", stdin=b"{}")
    assert angles.returncode == 2 and angles.stderr.startswith(b"fk: error: -a: stdin cannot reach Dask workers")
    alone = run_fk("pose", ARM, PLANAR, "--scheduler", "tcp://127.0.0.1:1")
    assert alone.returncode == 2 and alone.stderr.decode().splitlines() == [
        "fk: error: --scheduler: names a Dask scheduler: give --executor dask too"]


def test_an_unreachable_scheduler_is_one_line(inputs):
    # the user's own Dask connect timeout is kept (fk's default is 5 s): the
    # error comes well before the default would have let it
    started = time.monotonic()
    done = run_fk_subprocess("pose", *inputs, "--executor", "dask", "--scheduler", "tcp://127.0.0.1:9",
                             env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "0.3s"})
    assert time.monotonic() - started < 4.5
    assert done.returncode == 2
    lines = done.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fk: error: tcp://127.0.0.1:9: cannot reach the Dask scheduler")


def test_a_local_cluster_for_the_run(inputs, tmp_path):
    local = run_fk("pose", *inputs, "--jobs", "1")
    done = run_fk_subprocess("pose", *inputs, "--executor", "dask", "--jobs", "2")
    assert (done.returncode, done.stdout, done.stderr) == (2, local.stdout, local.stderr)


def test_without_distributed_installed_one_line(monkeypatch, inputs):
    monkeypatch.setitem(sys.modules, "distributed", None)      # import distributed: ImportError
    done = run_fk("pose", *inputs, "--executor", "dask")
    assert done.returncode == 2
    assert done.stderr.decode().splitlines() == [
        "fk: error: --executor dask: needs Dask's distributed scheduler: pip install 'fkstack[dask]'"]


def test_fk_does_not_import_dask_unless_asked():
    code = ("import sys, fk_cli.main, fk_cli.batch, fk_cli.pose; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_environment())
    assert out.stdout.strip() == "[]", out.stderr


def test_dasks_own_log_lines_stay_off_fks_stderr():
    """Dask's config gives ``distributed.client`` its own level and handler:
    its "Couldn't gather keys, rescheduling" warning, logged as Ctrl-C stops
    a batch, once slipped past a level set only on the parent logger."""
    code = ("import logging, distributed, fk_cli.dask_executor as d; d._quiet(logging); "
            "logging.getLogger('distributed.client').warning('rescheduling'); "
            "logging.getLogger('distributed.scheduler').error('lost'); "
            "logging.getLogger('tornado.application').error('closed'); "
            "logging.getLogger('distributed.worker.memory').warning('late child')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_environment())
    assert (out.returncode, out.stderr) == (0, "")


def _interrupt_a_slow_batch(tmp_path, *where, to_group: bool, meanwhile=None):
    """Start a batch of slow files, send SIGINT once a worker is writing
    (to fk, or to its whole process group as a terminal does), and check
    that fk says so, exits 130 and leaves only whole files, none later
    (``meanwhile(paths)``, if given, runs while that is watched)."""
    doc = HUMANOID.read_text()
    frames = {"frames": [{"root": [i % 360, 0, 0, 0, 0, 0]} for i in range(60_000)]}
    (tmp_path / "long.json").write_text(json.dumps(frames))
    paths = []
    for k in range(8):
        (tmp_path / f"h{k}.json").write_text(doc)
        paths.append(tmp_path / f"h{k}.json")
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "pose", *map(str, paths), "-a",
                             str(tmp_path / "long.json"), "--executor", "dask", *where,
                             "-o", f"{out}/", "-q"], env=_environment(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        _wait_for(lambda: out.is_dir() and any(p.name.endswith(".tmp") for p in out.iterdir()),
                  what="a worker writing")
        if to_group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err.decode()
    assert err.decode().splitlines() == ["fk: interrupted (SIGINT)"]

    def listing():
        return sorted(p.name for p in out.iterdir()) if out.exists() else []

    finished = listing()
    assert len(finished) < len(paths)
    assert not any(name.endswith(".tmp") or name.startswith(".") for name in finished)
    # nothing renamed into place later, no temporary file left: the folder looked at until fk's
    # processes (a local cluster's among them) have all ended, and for 2 s at least, as a remote
    # cluster's workers outlive fk (a task still running stops within WATCH_SECONDS)
    helper = threading.Thread(target=meanwhile, args=(paths,)) if meanwhile else None
    if helper:
        helper.start()
    try:
        watched_until, deadline = time.monotonic() + (0 if to_group else 2.0), time.monotonic() + 60
        while True:
            assert listing() == finished
            if (time.monotonic() >= watched_until and not (helper and helper.is_alive())
                    and not _groups_alive([proc.pid])):
                break
            assert time.monotonic() < deadline, "timed out waiting for fk's processes to end"
            time.sleep(0.05)
    finally:
        if helper:
            helper.join()
    assert listing() == finished
    return paths


def test_ctrl_c_cancels_the_tasks_and_renames_nothing_afterwards(cluster, tmp_path):
    done = []

    def again(paths):          # while the outputs are watched
        done.append(run_fk_subprocess("info", paths[0], "--executor", "dask", "--scheduler", cluster.address))

    _interrupt_a_slow_batch(tmp_path, "--scheduler", cluster.address, to_group=False, meanwhile=again)
    assert done and done[0].returncode == 0, done and done[0].stderr.decode()    # the cluster is free again


def test_ctrl_c_at_a_terminal_stops_a_local_cluster_in_order(tmp_path):
    """The terminal signals the whole group: the local cluster's processes
    leave it to fk, which stops the tasks, then the cluster; no traceback."""
    _interrupt_a_slow_batch(tmp_path, "--jobs", "2", to_group=True)


def test_the_progress_bar_counts_finished_tasks(cluster, inputs, tmp_path):
    """On a terminal (stderr a pty here), the bar moves as tasks complete."""
    import pty

    master, slave = pty.openpty()
    try:
        proc = subprocess.Popen([sys.executable, "-m", "fk_cli.main", "pose", *map(str, inputs), "--executor",
                                 "dask", "--scheduler", cluster.address, "-o", f"{tmp_path / 'out'}/"],
                                env=_environment(), stdout=subprocess.DEVNULL, stderr=slave)
        os.close(slave)
        seen = b""
        while True:
            try:
                chunk = os.read(master, 4096)
            except OSError:            # the child closed the terminal
                break
            if not chunk:
                break
            seen += chunk
        assert proc.wait(timeout=60) == 2
    finally:
        os.close(master)
    text = seen.decode(errors="replace")
    assert "1/3 files" in text and "2/3 files" in text and "3/3 files" in text and "files/s" in text
    assert "s left" in text and "fk: 1 of 3 files failed" in text
