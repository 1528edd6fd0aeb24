"""Writing outputs: whole or not at all, and never over anything the user did
not name as the output.

Every file fk writes goes through this module. What happens depends on what
the output path is when fk writes it:

- ``-`` (or no ``-o``): standard output, written as produced.
- A FIFO, a character device (``/dev/null``), a socket, or a standard stream
  named as a path (``/dev/stdout``, ``/dev/fd/N``): written through, in
  order, never renamed over or replaced.
- A regular file, or a new name: written to a temporary file in the same
  folder and renamed over it only when complete (atomic), keeping an existing
  file's mode and owner. A file with several hard links is rewritten in place
  once the new content is complete, so its links stay one file (as vim and
  ``rsync --inplace`` do).
- A symlink: followed; its final target is replaced as above, in the
  target's own folder; the link stays. No folder is ever made through a
  dangling link.
- Missing folders are created (as ``mkdir -p``) when the output is written,
  not before: a command that fails creates nothing.

``plan`` checks outputs before any work: a folder, an input of the command
(the same file, through any link), two outputs of one name, or a folder that
cannot be created is refused up front. Files read later (glTF buffers, USD
layers, link meshes: ``fkcore.files`` records them all) are checked again
when the output is committed.

``all_or_nothing`` groups outputs (the frames of ``fk mesh -o f_{frame}.ply``,
a converted hierarchy and its angle set): none is renamed into place until
all are complete. Temporary files still pending are listed in ``PENDING``, so
a signal handler can remove them (``remove_pending``).
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import stat
import sys
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError
from .files import input_named_by

# temporary files and folders not yet renamed into place or removed
PENDING: set[str] = set()

# a termination signal that came at a moment it could not be raised (inside
# an import): nothing is committed once it is set
STOP_SIGNAL: int | None = None

# standard streams named as paths: written to the descriptor itself
_FD_PATHS = {"/dev/stdout": 1, "/dev/stderr": 2}


@dataclass(frozen=True)
class Target:
    """Where an output path leads, found when it is planned or written."""

    name: str                       # the path as the user gave it (for messages)
    kind: str                       # "stdout", "fd", "stream", "file"
    path: str | None = None         # where bytes go: the real file (links followed), or the stream's path
    fd: int | None = None           # "fd": the descriptor


def resolve(name) -> Target:
    """What writing to ``name`` would mean (see the module's docstring);
    InputError when it cannot be an output."""
    if name is None or str(name) == "-":
        return Target("-", "stdout")
    name = str(name)
    if not name:
        raise InputError("the output name is empty", "-o")
    fd = _descriptor_named(name)
    if fd is not None:
        return Target(name, "fd", fd=fd)
    try:
        st = os.stat(name)                       # follows links
    except FileNotFoundError:
        st = None
    except OSError as err:
        raise InputError(f"cannot write here: {err.strerror}", name) from None
    if st is not None:
        if stat.S_ISDIR(st.st_mode):
            raise InputError("is a folder; give a file name for the output", name)
        fd = _standard_stream_of(st)
        if fd is not None:           # a link (any path) to this process's stdin/stdout/stderr
            return Target(name, "fd", fd=fd)
        if not stat.S_ISREG(st.st_mode) or _in_system_folder(os.path.realpath(name)):
            return Target(name, "stream", path=name)
        _refuse_input(name, st)
        return Target(name, "file", path=os.path.realpath(name))
    real = os.path.realpath(name)
    if _in_system_folder(real):
        raise InputError(f"will not create a file in {os.path.dirname(real)!r}", name)
    if os.path.islink(name):
        # a dangling link: write its target, but create no folder over there
        if not os.path.isdir(os.path.dirname(real)):
            raise InputError(f"is a link to {real!r}, whose folder does not exist", name)
    else:
        _check_folder_can_exist(Path(name).parent, name)
    return Target(name, "file", path=real)


def plan(outputs, inputs=()) -> list[Target]:
    """Check every output before any work: each must be writable, none may be
    an input (``inputs``: paths the command will read, or has read), and no two
    may lead to the same file."""
    from .files import record_input

    for path in inputs:
        if path not in (None, "-"):
            record_input(path)
    targets = [resolve(name) for name in outputs]
    seen: dict[str, str] = {}
    for target in targets:
        if target.kind in ("stdout", "fd"):
            continue
        key = target.path
        if key in seen:
            raise InputError(f"two outputs lead to the same file {key!r} ({seen[key]!r} and {target.name!r})",
                             target.name)
        seen[key] = target.name
    return targets


def refuse_binary_terminal(name, what: str) -> None:
    """Binary data (``what``: "glb", "png") is not for a terminal: refused,
    with a hint, when ``name`` is stdout and stdout is one."""
    target = resolve(name)
    fd = 1 if target.kind == "stdout" else target.fd
    if fd is not None and os.isatty(fd):
        raise InputError(f"will not write binary {what} data to a terminal; redirect it (> out.{what}) "
                         "or pipe it to a program", target.name)


def _standard_stream_of(st: os.stat_result) -> int | None:
    """0, 1 or 2 when ``st`` is the file this process's stdin, stdout or
    stderr is (so ``-o link-to-stdout >> log`` appends to the log instead of
    replacing it)."""
    for fd in (1, 2, 0):
        try:
            own = os.fstat(fd)
        except OSError:
            continue
        if (own.st_dev, own.st_ino) == (st.st_dev, st.st_ino):
            return fd
    return None


def _in_system_folder(path: str) -> bool:
    """/dev and /proc hold the machine's nodes: nothing there is ever
    renamed over or created, whatever a link leads to."""
    return path == "/dev" or path.startswith(("/dev/", "/proc/")) and not path.startswith("/dev/shm/")


def _descriptor_named(name: str) -> int | None:
    if name in _FD_PATHS:
        return _FD_PATHS[name]
    for prefix in ("/dev/fd/", "/proc/self/fd/"):
        if name.startswith(prefix) and name[len(prefix):].isdigit():
            return int(name[len(prefix):])
    return None


def _refuse_input(name: str, st: os.stat_result) -> None:
    source = input_named_by(st)
    if source is None:
        return
    if os.path.normpath(source) == os.path.normpath(name):
        what = "is an input of this command"
    else:
        what = f"is the same file as the input {source!r}"
    raise InputError(f"{what}; writing it would destroy the input (choose another output)", name)


def _check_folder_can_exist(folder: Path, name: str) -> None:
    """The folder exists, or could be made: its nearest existing ancestor is
    a folder (not a file)."""
    probe = folder
    while not probe.exists():
        if probe.is_symlink():      # folders are never made through a dangling link
            raise InputError(f"its folder {str(probe)!r} is a link to a folder that does not exist", name)
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"cannot make its folder: {str(probe)!r} is not a folder", name)


# --- writing ------------------------------------------------------------------

_GROUPS: list[list] = []          # open all_or_nothing groups: commits waiting for the group's end


@contextlib.contextmanager
def open_output(name):
    """A binary stream writing ``name`` (``None`` or ``-``: stdout), whole or
    not at all; write errors (a full disk, a file size limit) become one
    InputError naming the output."""
    target = resolve(name)
    if target.kind == "stdout":
        stream = getattr(sys.stdout, "buffer", None)
        if stream is None:
            raise InputError("standard output is closed", "-o")
        yield stream
        stream.flush()
        return
    if target.kind in ("fd", "stream"):
        with _write_errors(target):
            if target.kind == "fd":
                sys.stdout.flush()
                stream = os.fdopen(os.dup(target.fd), "wb")
            else:
                stream = open(target.path, "wb", buffering=0 if _is_fifo(target.path) else -1)
            with stream:
                yield stream
        return
    with _write_errors(target):
        tmp = _temporary_beside(target)
        try:
            with os.fdopen(os.open(tmp, os.O_WRONLY), "wb") as stream:
                yield stream
            _commit(tmp, target)
        except BaseException:
            _discard(tmp)
            raise


@contextlib.contextmanager
def output_path(name, suffix: str | None = None):
    """A path for libraries that write by file name (OpenImageIO, USD), with
    ``name``'s extension (or ``suffix``, for ``-``); what they write there
    becomes ``name`` (as ``open_output`` writes it) when the block ends
    without error."""
    target = resolve(name)
    suffix = suffix or Path(str(name)).suffix
    if target.kind == "file":
        with _write_errors(target):
            tmp = _temporary_beside(target, suffix)
            try:
                yield tmp
                _require_written(tmp, target)
                _commit(tmp, target)
            except BaseException:
                _discard(tmp)
                raise
        return
    # a stream: build the file in a private folder, then copy it through
    import tempfile

    folder = tempfile.mkdtemp(prefix="fk-")
    PENDING.add(folder)
    try:
        tmp = os.path.join(folder, "out" + suffix)
        yield tmp
        _require_written(tmp, target)
        with open(tmp, "rb") as built, open_output(name) as out:
            while chunk := built.read(1 << 20):
                out.write(chunk)
    finally:
        _discard(folder)


@contextlib.contextmanager
def all_or_nothing():
    """Outputs written inside the block are renamed into place only when the
    block ends without error; on any error none of them is."""
    group: list = []
    _GROUPS.append(group)
    try:
        yield
    except BaseException:
        _GROUPS.remove(group)
        for tmp, _ in reversed(group):
            _discard(tmp)
        raise
    _GROUPS.remove(group)
    try:
        for tmp, target in group:       # every check first: a refusal leaves none in place
            _check_placing(target)
        with _signals_held():           # then the renames, which a signal cannot split
            for tmp, target in group:
                with _write_errors(target):
                    _place(tmp, target, checked=True)
    except BaseException:
        for tmp, _ in reversed(group):  # deepest first: the folders made for them go too
            _discard(tmp)
        raise


def remove_pending() -> None:
    """Remove every temporary file and folder not yet in place (on a signal)."""
    for path in list(PENDING):
        _discard(path)


def _commit(tmp: str, target: Target) -> None:
    if _GROUPS:
        _GROUPS[-1].append((tmp, target))
    else:
        _place(tmp, target)


def _check_placing(target: Target) -> os.stat_result | None:
    """What stands where the target goes, once it may be replaced: not while
    a deferred signal is pending, never an input (files read after planning,
    such as buffers and layers, count too)."""
    if STOP_SIGNAL is not None:
        from .errors import Interrupted

        raise Interrupted(STOP_SIGNAL)
    try:
        st = os.stat(target.path)
    except FileNotFoundError:
        return None
    _refuse_input(target.name, st)
    return st


def _place(tmp: str, target: Target, checked: bool = False) -> None:
    """Put the complete temporary file where the target is."""
    st = _check_placing(target) if not checked else _stat_or_none(target.path)
    if st is not None and stat.S_ISREG(st.st_mode) and st.st_nlink > 1:
        _rewrite_in_place(tmp, target.path)
        _discard(tmp)
        return
    if st is not None and stat.S_ISREG(st.st_mode):
        _keep_mode_and_owner(tmp, st)
    os.replace(tmp, target.path)
    PENDING.discard(tmp)
    _MADE_FOR.pop(tmp, None)


def _rewrite_in_place(tmp: str, path: str) -> None:
    """Copy the complete new content over a hard-linked file: its space is
    reserved first (a full disk fails before the file is touched), and no
    signal can stop the copy half-way."""
    size = os.path.getsize(tmp)
    with open(tmp, "rb") as src, open(path, "r+b") as dst:
        if size and hasattr(os, "posix_fallocate"):
            try:
                os.posix_fallocate(dst.fileno(), 0, size)
            except OSError as err:
                if err.errno not in (errno.EOPNOTSUPP, errno.EINVAL):   # a file system that cannot reserve
                    raise
        with _signals_held():
            while chunk := src.read(1 << 20):
                dst.write(chunk)
            dst.truncate()
            dst.flush()


def _stat_or_none(path: str) -> os.stat_result | None:
    try:
        return os.stat(path)
    except FileNotFoundError:
        return None


@contextlib.contextmanager
def _signals_held():
    """SIGINT, SIGTERM and SIGHUP wait until the block is done (then they are
    delivered as usual)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def temporary_of(name: str) -> int | None:
    """The process id in a temporary file name ``_temporary_beside`` makes
    (``.NAME.PID.HEX.tmp``), or None for any other name."""
    import re

    found = re.fullmatch(r"\..+\.(\d+)\.[0-9a-f]{8}\.tmp", name)
    return int(found.group(1)) if found else None


def _temporary_beside(target: Target, suffix: str = ".tmp") -> str:
    """A new hidden file next to the target's real path, created exclusively
    (tempfile.mkstemp would do, but importing it costs more than a small
    ``fk pose``, and it makes files 0600 rather than honouring umask)."""
    folder = os.path.dirname(target.path)
    made = _make_folders(folder)
    base = os.path.basename(target.path)
    for _ in range(100):
        tmp = os.path.join(folder, f".{base}.{os.getpid()}.{os.urandom(4).hex()}{suffix}")
        PENDING.add(tmp)              # listed before it exists: a signal in between cannot leak it
        if made:
            _MADE_FOR[tmp] = made
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:       # another's: never ours to remove
            PENDING.discard(tmp)
            _MADE_FOR.pop(tmp, None)
            continue
        return tmp
    raise InputError("cannot create a temporary file beside it", target.name)


# folders made for a temporary file, removed again if it is discarded
_MADE_FOR: dict[str, list[str]] = {}


def _make_folders(folder: str) -> list[str]:
    """``mkdir -p folder``; the folders it made, deepest first."""
    missing = []
    probe = folder
    while probe and not os.path.isdir(probe):
        missing.append(probe)
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    os.makedirs(folder, exist_ok=True)
    return missing


def _keep_mode_and_owner(tmp: str, st: os.stat_result) -> None:
    os.chmod(tmp, stat.S_IMODE(st.st_mode))
    if hasattr(os, "chown"):
        with contextlib.suppress(OSError):      # only root may give a file away
            os.chown(tmp, st.st_uid, st.st_gid)


def _require_written(tmp: str, target: Target) -> None:
    """A library that said nothing but wrote nothing has failed."""
    if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
        raise InputError("cannot write: the writer produced no data", target.name)


def _discard(path: str) -> None:
    """Remove a temporary file or folder, and the folders made for it if
    nothing else came into them."""
    with contextlib.suppress(OSError):
        if os.path.isdir(path) and not os.path.islink(path):
            import shutil

            shutil.rmtree(path, ignore_errors=True)
        else:
            os.unlink(path)
    PENDING.discard(path)             # only once it is gone: a signal meanwhile leaves it listed
    for folder in _MADE_FOR.pop(path, []):
        with contextlib.suppress(OSError):
            os.rmdir(folder)          # fails, as it should, once something else is inside


def _is_fifo(path: str) -> bool:
    with contextlib.suppress(OSError):
        return stat.S_ISFIFO(os.stat(path).st_mode)
    return False


# errors that mean the output could not be written, not that fk has a bug
_WRITE_ERRNOS = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EIO, errno.EROFS, errno.EACCES, errno.EPERM,
                 errno.ENOTDIR, errno.ENAMETOOLONG, errno.EISDIR, errno.ENXIO, errno.ELOOP, errno.EEXIST,
                 errno.EBADF}


@contextlib.contextmanager
def _write_errors(target: Target):
    try:
        yield
    except BrokenPipeError:
        raise
    except OSError as err:
        if err.errno not in _WRITE_ERRNOS:
            raise
        raise InputError(f"cannot write: {err.strerror or err}", target.name) from None


class StandardOutput(io.RawIOBase):
    """Descriptor 1 as the command line's stdout: a failed write (a full
    disk, a file size limit, a closed descriptor) is one InputError naming
    stdout; a closed pipe stays BrokenPipeError (fk then ends quietly)."""

    def __init__(self, fd: int | None):
        self.fd = fd
        self.failed = False        # reported once; what is still buffered is dropped

    def writable(self) -> bool:
        return True

    def fileno(self) -> int:
        if self.fd is None:
            raise OSError(errno.EBADF, "standard output is closed")
        return self.fd

    def isatty(self) -> bool:
        return self.fd is not None and os.isatty(self.fd)

    def write(self, data) -> int:
        if self.failed:
            return len(data)
        if self.fd is None:
            self.failed = True
            raise InputError("standard output is closed", "<stdout>")
        try:
            return os.write(self.fd, data)
        except BrokenPipeError:
            raise
        except OSError as err:
            self.failed = True
            raise InputError(f"cannot write: {err.strerror}", "<stdout>") from None


def checked_stdout() -> None:
    """Make sys.stdout a stream whose write errors are InputErrors (see
    StandardOutput); called once by the command line."""
    old = sys.stdout
    fd = None
    try:
        fd = old.fileno() if old is not None else None
    except (OSError, ValueError, AttributeError):
        fd = None
    buffer = io.BufferedWriter(StandardOutput(fd), 1 << 16)
    sys.stdout = io.TextIOWrapper(buffer, encoding="utf-8", errors="backslashreplace",
                                  line_buffering=bool(fd is not None and os.isatty(fd)))
