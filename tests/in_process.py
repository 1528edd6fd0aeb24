"""Running ``fk`` inside the test process, as a child process would run it.

Starting an interpreter costs more than most fk commands, so the tests run
the installed ``fk``'s own entry point (``fk_cli.main.entry``: fk's signal
handlers, its checked stdout, its exit code) in this process, with what a
fresh ``python -m fk_cli.main`` would have:

- descriptors 0, 1 and 2 are stdin (a pipe holding the bytes given, or
  /dev/null) and two temporary files, and sys.stdin, sys.stdout and
  sys.stderr are new streams on them: fileno(), isatty(), ``-o /dev/stdout``,
  ``/proc/self/fd/1`` and C libraries writing to descriptor 2 behave as in
  a child, and ``--jobs`` workers fork with fk's own handlers and streams;
- its argv, working folder and environment (PYTHONWARNINGS left out, as
  the subprocess runs had it), tempfile's folder taken from that
  environment;
- Python's default warning filters, warnings printed on stderr; numpy's
  default floating-point error handling, and huge pages for its arrays only
  if the environment asks (as fk's entry has numpy at import); logging
  without pytest's handlers (its last resort prints warnings on stderr);
- fk's process-wide state (outputs pending, limits, inputs read, --debug's
  library output, the signal received) as at import;
- what fk registers with atexit runs when the command ends, as at its
  process's exit.

All of it, every signal handler, the signal mask, the interval timer and
the umask are restored afterwards, so runs do not see each other. What
needs a process of its own runs in one (``conftest.run_fk_subprocess``):
signals sent to fk, resource limits, interpreter start-up (what is
imported) and shutdown (flushing a closed or full stdout, SIGPIPE),
terminals, the installed script.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import dataclasses
import logging
import os
import signal
import subprocess
import sys
import tempfile
import threading
import traceback
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(argv, stdin: bytes | None = None, cwd=None, env=None) -> subprocess.CompletedProcess:
    """``fk ARGV`` in this process: its exit code and what it wrote on
    stdout and stderr (bytes), as ``subprocess.run`` would give them."""
    from fk_cli import main as fk_main

    args = [str(a) for a in argv]
    environment = child_environment(env)
    if "_ARGCOMPLETE" in environment:        # argcomplete ends its process with os._exit
        raise ValueError("shell completion ends the process: run it with run_fk_subprocess")
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        with contextlib.ExitStack() as stack:
            stack.enter_context(_signal_state())
            stack.enter_context(_descriptors(stack.enter_context(_stdin(stdin)), out.fileno(), err.fileno()))
            streams = stack.enter_context(_standard_streams())
            stack.enter_context(_process(args, fk_main.__file__, cwd or ROOT, environment))
            stack.enter_context(_fresh_warnings())
            stack.enter_context(_fresh_numpy(environment))
            stack.enter_context(_fresh_logging())
            stack.enter_context(_fk_state())
            exit_functions = stack.enter_context(_exit_functions_of_fk())
            code = _exit_code(fk_main.entry)
            _run_exit_functions(exit_functions)
            _close(streams + [sys.stdin, sys.stdout, sys.stderr])
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(["fk", *args], code, out.read(), err.read())


def child_environment(env=None) -> dict[str, str]:
    """The environment fk runs with: this one without PYTHONWARNINGS (the
    suite's own warning settings are not fk's), and ``env`` on top."""
    full = dict(os.environ)
    full.pop("PYTHONWARNINGS", None)
    full.update(env or {})
    return full


def reset_fk_state() -> None:
    """fk's process-wide state as at import: what a command sets (limits
    from --max-*, the inputs it read, --debug's library output, a signal
    received) and the bookkeeping its cleanups restore."""
    from fk_cli import batch, running, signals
    from fkcore import diagnostics, files, limits, output

    output.PENDING.clear()
    output.STOP_SIGNAL = None
    output._GROUPS.clear()
    output._MADE_FOR.clear()
    files.forget_inputs()
    fresh = limits.Limits()
    for field in dataclasses.fields(fresh):
        setattr(limits.LIMITS, field.name, getattr(fresh, field.name))
    diagnostics.SHOW_LIBRARY_OUTPUT = False
    diagnostics._last[0] = ""
    diagnostics._depth[0] = 0
    running._depth = 0
    signals.received = None
    signals.unwinding = False
    signals.worker_idle = False
    batch._in_worker = False


# --- the pieces of a process, each set up and restored ------------------------

@contextlib.contextmanager
def _fk_state():
    """fk's state fresh for the run, and afterwards as the test had it (a
    test may have set a limit for its own library calls)."""
    from fk_cli import signals
    from fkcore import diagnostics, files, limits, output

    pending, inputs = set(output.PENDING), dict(files._INPUTS)
    saved_limits = dataclasses.replace(limits.LIMITS)
    saved = [(output, "STOP_SIGNAL"), (diagnostics, "SHOW_LIBRARY_OUTPUT"), (signals, "received"),
             (signals, "unwinding"), (signals, "worker_idle")]
    saved = [(module, name, getattr(module, name)) for module, name in saved]
    last = diagnostics._last[0]
    reset_fk_state()
    try:
        yield
    finally:
        reset_fk_state()
        output.PENDING.update(pending)
        files._INPUTS.update(inputs)
        for field in dataclasses.fields(saved_limits):
            setattr(limits.LIMITS, field.name, getattr(saved_limits, field.name))
        for module, name, value in saved:
            setattr(module, name, value)
        diagnostics._last[0] = last


def _exit_code(entry) -> int:
    """The exit status ``entry()`` ends a process with."""
    try:
        entry()
    except SystemExit as done:
        if done.code is None:
            return 0
        if isinstance(done.code, int):
            return done.code & 0xFF
        sys.stderr.write(f"{done.code}\n")
        return 1
    except BaseException:        # what escapes a process's main: its traceback, exit 1
        traceback.print_exc()
        return 1
    return 0


@contextlib.contextmanager
def _signal_state():
    """Every Python-level signal handler, the signal mask and the interval
    timer (fk installs handlers for SIGINT, SIGTERM, SIGHUP and SIGALRM)."""
    handlers = {}
    for number in signal.valid_signals():
        with contextlib.suppress(OSError, ValueError):
            handlers[number] = signal.getsignal(number)
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, [])
    timer = signal.getitimer(signal.ITIMER_REAL)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, *timer)
        for number, handler in handlers.items():
            if handler is not None and signal.getsignal(number) is not handler:
                signal.signal(number, handler)
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


@contextlib.contextmanager
def _stdin(data: bytes | None):
    """A descriptor to read stdin from: /dev/null for None (as under
    pytest's capture, which child processes inherited), else a pipe holding
    ``data``, fed by a thread when it is more than a pipe holds."""
    if data is None:
        fd = os.open(os.devnull, os.O_RDONLY)
        try:
            yield fd
        finally:
            os.close(fd)
        return
    read_end, write_end = os.pipe()
    feeder = None
    try:
        if not _fits_in_pipe(write_end, len(data)):
            feeder = threading.Thread(target=_feed, args=(write_end, data), daemon=True)
            feeder.start()
        else:
            _feed(write_end, data)
        yield read_end
    finally:
        os.close(read_end)                  # a feeder still writing gets EPIPE and stops
        if feeder is not None:
            feeder.join()


def _fits_in_pipe(fd: int, size: int) -> bool:
    import fcntl

    if size <= 1 << 16:                     # what a Linux pipe holds by default
        return True
    if size > 1 << 20:                      # more would be kernel memory for nothing: a thread feeds it
        return False
    with contextlib.suppress(OSError, AttributeError):
        return fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, size) >= size
    return False


def _feed(fd: int, data: bytes) -> None:
    with contextlib.suppress(BrokenPipeError):
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
    os.close(fd)


@contextlib.contextmanager
def _descriptors(stdin_fd: int, stdout_fd: int, stderr_fd: int):
    """Descriptors 0, 1 and 2 pointed at the run's own files, and back."""
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(Exception):
            stream.flush()                  # what pytest's streams hold goes where it belongs
    saved = [os.dup(fd) for fd in (0, 1, 2)]
    try:
        for fd, target in enumerate((stdin_fd, stdout_fd, stderr_fd)):
            os.dup2(target, fd)
        yield
    finally:
        _flush_c_streams()                  # what C libraries buffered is the run's output
        for fd, copy in enumerate(saved):
            os.dup2(copy, fd)
            os.close(copy)


def _flush_c_streams() -> None:
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def _standard_streams():
    """sys.stdin, sys.stdout and sys.stderr as Python makes them at start-up
    (same encoding, errors and buffering as this process's), on descriptors
    0, 1 and 2; the streams made, to close once the run is done."""
    import io

    def made_like(original, fd: int, mode: str):
        original = original if original is not None else sys.__stderr__
        raw = io.FileIO(fd, mode, closefd=False)
        unbuffered = "w" in mode and isinstance(getattr(original, "buffer", None), io.FileIO)
        binary = raw if unbuffered else (io.BufferedReader(raw) if mode == "rb" else io.BufferedWriter(raw))
        return io.TextIOWrapper(binary, encoding=getattr(original, "encoding", None) or "utf-8",
                                errors=getattr(original, "errors", None) or "strict",
                                line_buffering=getattr(original, "line_buffering", False),
                                write_through=getattr(original, "write_through", False))

    saved = sys.stdin, sys.stdout, sys.stderr
    made = [made_like(sys.__stdin__, 0, "rb"), made_like(sys.__stdout__, 1, "wb"),
            made_like(sys.__stderr__, 2, "wb")]
    sys.stdin, sys.stdout, sys.stderr = made
    try:
        yield made
    finally:
        sys.stdin, sys.stdout, sys.stderr = saved


def _close(streams) -> None:
    """Flush and close the run's streams while their descriptors are still
    the run's: nothing they hold can reach the suite's output later (the
    descriptors themselves stay open)."""
    for stream in streams:
        with contextlib.suppress(Exception):
            stream.flush()
        with contextlib.suppress(Exception):
            stream.close()


@contextlib.contextmanager
def _process(args: list[str], program: str, cwd, environment: dict[str, str]):
    """argv, working folder, environment, umask and tempfile's folder."""
    saved_argv, saved_cwd, saved_env = sys.argv, os.getcwd(), dict(os.environ)
    umask = os.umask(0o022)
    os.umask(umask)
    saved_tempdir = tempfile.tempdir
    sys.argv = [program, *args]           # as python -m sets it
    try:
        _set_environment(environment)
        tempfile.tempdir = None           # found again from the run's TMPDIR, as a new process does
        os.chdir(cwd)
        yield
    finally:
        os.chdir(saved_cwd)
        _set_environment(saved_env)
        tempfile.tempdir = saved_tempdir
        os.umask(umask)
        sys.argv = saved_argv


def _set_environment(wanted: dict[str, str]) -> None:
    for name in [n for n in os.environ if n not in wanted]:
        del os.environ[name]
    for name, value in wanted.items():
        if os.environ.get(name) != value:
            os.environ[name] = value


@contextlib.contextmanager
def _fresh_warnings():
    """The warning filters a new interpreter starts with (no -W, no
    PYTHONWARNINGS), warnings printed on stderr rather than recorded by
    pytest, and each shown again as in a new process."""
    with warnings.catch_warnings():
        warnings.resetwarnings()           # also forgets which were already shown
        warnings.filterwarnings("default", category=DeprecationWarning, module="__main__", append=True)
        for category in (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning):
            warnings.simplefilter("ignore", category, append=True)
        warnings.showwarning = _print_warning
        yield


def _print_warning(message, category, filename, lineno, file=None, line=None) -> None:
    stream = file if file is not None else sys.stderr
    if stream is None:
        return
    with contextlib.suppress(OSError):
        stream.write(warnings.formatwarning(message, category, filename, lineno, line))


@contextlib.contextmanager
def _fresh_numpy(environment: dict[str, str]):
    """numpy's floating-point error handling as at import, and its use of
    huge pages as fk's process has it: fk's entry sets NUMPY_MADVISE_HUGEPAGE
    to 0 unless the environment has it, before numpy reads it at import. In
    this process numpy was imported long before (by the suite, with its own
    default, huge pages on), and every large array of an in-process run was
    madvised for huge pages as no fk process's is: each huge-page fault
    zeroed 2 MB, most of two tests' 1.85 s of system time."""
    import numpy as np
    from numpy._core import multiarray

    saved_err = np.seterr(divide="warn", over="warn", invalid="warn", under="ignore")
    saved_call = np.seterrcall(None)
    saved_hugepage = multiarray._get_madvise_hugepage()
    with contextlib.suppress(ValueError):       # as numpy, which would refuse it at import
        multiarray._set_madvise_hugepage(int(environment.get("NUMPY_MADVISE_HUGEPAGE", "0")))
    try:
        yield
    finally:
        multiarray._set_madvise_hugepage(saved_hugepage)
        np.seterr(**saved_err)
        np.seterrcall(saved_call)


@contextlib.contextmanager
def _fresh_logging():
    """The root logger as a new process has it: level WARNING and no
    handlers (pytest's capture its own), so the last-resort handler prints
    on the run's stderr."""
    root = logging.getLogger()
    handlers, level, disabled = root.handlers[:], root.level, logging.root.manager.disable
    for handler in handlers:
        root.removeHandler(handler)
    root.setLevel(logging.WARNING)
    logging.disable(logging.NOTSET)
    try:
        yield
    finally:
        for handler in root.handlers[:]:
            root.removeHandler(handler)
        for handler in handlers:
            root.addHandler(handler)
        root.setLevel(level)
        logging.disable(disabled)


@contextlib.contextmanager
def _exit_functions_of_fk():
    """What fk's own modules register with atexit during the run (a
    stdin's temporary folder), collected to run when the command ends;
    libraries' registrations (made once, at import) stay the process's."""
    collected: list[tuple] = []
    register = atexit.register

    def register_for_run(func, *args, **kwargs):
        caller = sys._getframe(1).f_globals.get("__name__", "")
        if caller.partition(".")[0] in ("fkcore", "fk_cli"):
            collected.append((func, args, kwargs))
            return func
        return register(func, *args, **kwargs)

    atexit.register = register_for_run
    try:
        yield collected
    finally:
        atexit.register = register


def _run_exit_functions(collected) -> None:
    """Last registered first, an error reported and the next run, as at exit."""
    while collected:
        func, args, kwargs = collected.pop()
        try:
            func(*args, **kwargs)
        except BaseException:
            sys.stderr.write(f"Exception ignored in atexit callback: {func!r}\n")
            traceback.print_exc()

