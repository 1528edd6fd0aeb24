"""Helpers for the hostile-input suites: run fk, assert it refused cleanly.

The contract every bad input is held to (README, "What fk promises"): exit
code 2, exactly one line on stderr, ``fk: error: SOURCE: problem``, naming
the file (or option) at fault, no traceback, and nothing created or changed
in the folder the command ran in. Tests build their hostile files in a
temporary folder (never a real device node: these tests run as root).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from tests.conftest import ROOT


@dataclass
class Outcome:
    code: int
    stdout: bytes
    stderr: bytes
    seconds: float = 0.0
    max_rss_mib: float = 0.0

    @property
    def error_lines(self) -> list[str]:
        return self.stderr.decode("utf-8", "replace").splitlines()


def run_in_process(*args, stdin: bytes = b"", cwd=None) -> Outcome:
    """``fk ARGS`` run inside this process (fast: no interpreter start-up),
    with stdin, stdout and stderr of its own (tests/in_process.py)."""
    from tests.in_process import run

    started = time.perf_counter()
    result = run(args, stdin=stdin, cwd=cwd)
    return Outcome(result.returncode, result.stdout, result.stderr, time.perf_counter() - started)


# Runs fk in a grandchild and reports its peak memory. A child's peak
# (wait4's ru_maxrss) counts the pages it shared with its parent before
# exec: forked from a test worker of 400 MB, every fk "took" 400 MB. Forked
# from this small launcher instead, its peak is fk's own.
_LAUNCHER = """
import os, resource, signal, sys
limit, report, *command = sys.argv[1:]
pid = os.fork()
if pid == 0:
    if int(limit):
        resource.setrlimit(resource.RLIMIT_AS, (int(limit) << 20, int(limit) << 20))
    os.execv(command[0], command)
signal.signal(signal.SIGTERM, lambda *_: os.kill(pid, signal.SIGKILL))
_, status, usage = os.wait4(pid, 0)
with open(report, "w") as out:
    out.write(str(usage.ru_maxrss))
if os.WIFSIGNALED(status):
    signal.signal(os.WTERMSIG(status), signal.SIG_DFL)
    os.kill(os.getpid(), os.WTERMSIG(status))
sys.exit(os.waitstatus_to_exitcode(status))
"""


def run_subprocess(*args, stdin: bytes | None = None, cwd=None, timeout: float = 60,
                   memory_mib: int | None = None) -> Outcome:
    """``fk ARGS`` in a process of its own, timed, with its peak memory; with
    ``memory_mib`` its address space is capped there (so a runaway
    allocation fails fast instead of taking the machine)."""
    import tempfile

    from tests.in_process import child_environment

    env = child_environment({"PYTHONPATH": str(ROOT)})
    report = tempfile.NamedTemporaryFile(prefix="fk-peak-", delete=False)
    report.close()
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-I", "-c", _LAUNCHER, str(memory_mib or 0), report.name,
                             sys.executable, "-m", "fk_cli.main", *map(str, args)], cwd=cwd or ROOT, env=env,
                            stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    chunks = {"out": b"", "err": b""}

    def drain(stream, key):
        chunks[key] = stream.read()

    readers = [threading.Thread(target=drain, args=(proc.stdout, "out")),
               threading.Thread(target=drain, args=(proc.stderr, "err"))]
    for reader in readers:
        reader.start()
    if stdin is not None:
        try:
            proc.stdin.write(stdin)
        except BrokenPipeError:
            pass
        proc.stdin.close()
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.terminate()                 # the launcher kills fk, then itself
        proc.wait()
        raise AssertionError(f"fk {' '.join(map(str, args))} ran over {timeout} s") from None
    finally:
        for reader in readers:
            reader.join()
        peak = Path(report.name).read_text() or "0"
        os.unlink(report.name)
    return Outcome(proc.returncode, chunks["out"], chunks["err"], time.perf_counter() - started, int(peak) / 1024)


def snapshot(folder) -> dict[str, tuple]:
    """Every entry under ``folder``: kind, mode, size and content hash (or
    link target), to tell that a command created or changed nothing."""
    state = {}
    for dirpath, dirnames, filenames in os.walk(folder):
        for name in dirnames + filenames:
            path = Path(dirpath) / name
            st = path.lstat()
            if path.is_symlink():
                state[str(path)] = ("link", os.readlink(path))
            elif path.is_file():
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                state[str(path)] = ("file", st.st_mode, st.st_size, digest)
            else:
                state[str(path)] = ("other", st.st_mode)
    return state


def assert_refused(outcome: Outcome, *names: str, code: int = 2) -> str:
    """One ``fk: error:`` line on stderr naming every one of ``names``, exit
    ``code``, nothing on stdout; returns the line."""
    lines = outcome.error_lines
    assert outcome.code == code, f"exit {outcome.code}, stderr: {outcome.stderr.decode(errors='replace')[-2000:]}"
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {lines[:8]}"
    line = lines[0]
    assert line.startswith("fk: error: "), line
    assert "Traceback" not in line and "internal error" not in line, line
    for name in names:
        assert str(name) in line, f"{name!r} not named in {line!r}"
    assert outcome.stdout == b"", outcome.stdout[:200]
    return line
