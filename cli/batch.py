"""Running a subcommand over many hierarchy files: --from-list, --jobs, progress.

Each file runs as its own ``fk <command> FILE ...`` with ``{stem}`` in the
output replaced by the file's stem (or, when -o is a folder, the output
named ``<folder>/<stem><ext>``). Files run in order, or on ``--jobs N``
worker processes (0: one per core); outputs are the same bytes whatever N
is. A file that fails is reported on stderr with its error, the others still
run, and the batch exits 2 with a summary when any failed. With
``--executor dask`` the same tasks run on a Dask cluster instead
(``dask_executor``), with the same contract.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from . import exitcodes

DEFAULT_EXTENSIONS = {"pose": ".csv", "plot": ".png", "mesh": ".glb", "info": None}   # convert: --to


def add_arguments(parser, split_frames: bool = False) -> None:
    """The batch options; ``split_frames`` for fk pose (the others take it
    unlisted, so that using it says it is fk pose's)."""
    import argparse

    group = parser.add_argument_group("batch")
    group.add_argument("--from-list", metavar="FILE", help="read more hierarchy paths, one per line ('-': stdin)")
    group.add_argument("--glob", metavar="PATTERN", action="append", default=[],
                       help="add the files matching PATTERN, expanded by fk in sorted order ('**' recurses), "
                            "for lists too long for the shell (repeatable)")
    group.add_argument("--jobs", type=int, default=1, metavar="N",
                       help="files processed in parallel worker processes (default 1; 0: one per usable core; "
                            "never more than the files)")
    group.add_argument("--executor", choices=("local", "dask"), default="local",
                       help="where files run: local worker processes (default), or one Dask task per file "
                            "(needs pip install 'fkstack[dask]'; outputs on a file system every worker reaches)")
    group.add_argument("--split-frames", type=int, metavar="N",
                       help="fk pose of one long angle set or animation: N frames a task across the workers "
                            "(--jobs, or --executor dask), joined in order into one table, the same bytes as "
                            "without it" if split_frames else argparse.SUPPRESS)
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="--executor dask: the Dask scheduler (tcp://HOST:8786; default "
                            "$DASK_SCHEDULER_ADDRESS, else a local cluster of --jobs workers for the run)")


def inputs(args) -> list[str]:
    from fkcore.errors import InputError

    paths = list(args.hierarchy)
    if args.from_list:
        from fkcore.files import read_input

        data = read_input(args.from_list, what="a list of files")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError as err:
            line = data[:err.start].count(b"\n") + 1
            raise InputError(f"line {line}: not UTF-8 text", "<stdin>" if args.from_list == "-" else args.from_list) from None
        paths += [line.strip() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    import glob

    for pattern in args.glob:
        matches = sorted(glob.glob(pattern, recursive=True))
        if not matches:
            raise InputError("matches no file", pattern)
        paths += matches
    return paths


def is_batch(args) -> bool:
    """Several inputs, a list or pattern of them, --jobs, or an output folder
    (OUT/, with its slash: the one input's output goes inside it) or
    pattern ({stem}: one input's output is named by it too, as in a shell
    loop over files)."""
    output = getattr(args, "output", None) or ""
    named_per_input = output.endswith("/") or "{stem}" in output
    return (len(args.hierarchy) > 1 or bool(args.from_list) or bool(args.glob) or args.jobs != 1 or named_per_input
            or getattr(args, "executor", "local") != "local" or bool(getattr(args, "scheduler", None))
            or getattr(args, "split_frames", None) is not None)


def run(command: str, module, args) -> int:
    """Run ``command`` (its ``module``'s run) for every input, each on a copy
    of the parsed options with its own input and output."""
    from fkcore.errors import InputError

    if getattr(args, "explain", None) is not None:      # (a batch joins tables: the text would become rows)
        raise InputError("prints one hierarchy's walk on stdout, not a batch's: give one file, without "
                         "--jobs, --glob, --from-list or an output folder or {stem}", "--explain")
    paths = inputs(args)
    if not paths:
        raise InputError("no hierarchy files given", "--from-list")
    output = getattr(args, "output", None)
    folder = output is not None and "{stem}" not in output and (output.endswith("/") or Path(output).is_dir())
    if output is not None and "{stem}" not in output and not folder and len(paths) > 1:
        raise InputError("several inputs need {stem} in the output (e.g. out/{stem}.csv) or a folder "
                         "(an existing one, or OUT/ with a slash)", output)
    if args.jobs < 0:
        raise InputError(f"must be 0 (one per usable core) or more, got {args.jobs}", "--jobs")
    if output in (None, "-") and getattr(args, "format", None) == "parquet":
        raise InputError("a batch joins its tables on stdout as text; Parquet tables need a file each: "
                         "-o OUT/{stem}.parquet or a folder", "--format")
    if len(paths) > 1 and "-" in (getattr(args, "angles", None), *paths):
        raise InputError("stdin can feed one file, not a batch: give the angle set or hierarchy as a file",
                         "-a" if getattr(args, "angles", None) == "-" else "-")
    jobs = worker_count(args.jobs, len(paths))
    dask = getattr(args, "executor", "local") == "dask"
    if getattr(args, "scheduler", None) and not dask:
        raise InputError("names a Dask scheduler: give --executor dask too", "--scheduler")
    if dask and "-" in (getattr(args, "angles", None), *paths):
        raise InputError("stdin cannot reach Dask workers: give the angle set or hierarchy as a file",
                         "-a" if getattr(args, "angles", None) == "-" else "-")
    address = None
    if dask:
        from . import dask_executor

        dask_executor.load_distributed()                 # missing: one line, before any work
        address = dask_executor.scheduler_address(args)
        if address is not None:
            _refuse_relative(paths, output, args)
    if getattr(args, "split_frames", None) is not None:
        from . import split_frames

        return split_frames.run(command, module, args, paths, lambda tasks: run_tasks(
            tasks, worker_count(args.jobs, len(tasks)), address, dask, lambda: None))
    if len(paths) == 1 and output is not None and "{stem}" not in output and not folder:
        output = None              # one input: its output is the file named, as without --jobs
    extension = _extension(command, args)
    if folder and output is not None and not extension:
        raise InputError("give the target format with --to to write into a folder", output)
    targets = [_target_for(output, path, extension) for path in paths]
    _refuse_collisions(paths, targets)
    from .output import inputs_of, plan

    plan([t for t in targets if t is not None], paths + inputs_of(args))
    tasks = [(module.__name__, _for_one(args, path, target)) for path, target in zip(paths, targets)]
    progress = _Progress(len(tasks), enabled=sys.stderr.isatty() and not getattr(args, "quiet", False))
    results = run_tasks(tasks, jobs, address, dask, progress.step)
    progress.done()
    sys.stdout.flush()
    sys.stdout.buffer.write(joined_output(command, args, paths, [out if code == 0 else b""
                                                                 for code, out, _ in results]))
    sys.stdout.buffer.flush()
    failed = 0
    for path, (code, out, err) in zip(paths, results):   # input order: the same report whatever --jobs is
        for line in err.splitlines(keepends=True):
            if line.startswith("fk: error: ") and path not in line:
                line = f"fk: error: {path}: {line[len('fk: error: '):]}"    # say which file of the batch
            sys.stderr.write(line)
        failed += code != 0
    if failed:
        if len(results) > 1:         # (one file's own error line says it all)
            sys.stderr.write(f"fk: {failed} of {len(results)} files failed\n")
        return exitcodes.BAD_INPUT
    return exitcodes.OK


def run_tasks(tasks, jobs: int, address, dask: bool, on_done) -> list[tuple[int, bytes, str]]:
    """Every task's (exit code, stdout, stderr), in input order: in this
    process, in ``jobs`` forked workers, or as Dask tasks; ``on_done()``
    after each."""
    if dask:
        from . import dask_executor

        return dask_executor.run_tasks(tasks, address, jobs, on_done)
    results = []
    if jobs == 1:
        for task in tasks:
            results.append(_one(task))
            on_done()
        return results

    def collect(result):
        results.append(result)
        on_done()

    _in_workers(tasks, jobs, collect)
    return results


# workers beyond this many per usable core only cost memory
MAX_WORKERS_PER_CORE = 4


def worker_count(requested: int, n_files: int) -> int:
    """Workers for a batch: ``requested`` (0: one per usable core), never more
    than the files, nor than a few per usable core."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    wanted = cores if requested == 0 else requested
    return max(1, min(wanted, n_files, MAX_WORKERS_PER_CORE * cores))


def _extension(command: str, args) -> str:
    """What a batch's files are called in an output folder: ``--to`` for
    convert, else the command's default."""
    if command == "convert":
        from .convert import target_extension

        return target_extension(args) or ""
    return DEFAULT_EXTENSIONS.get(command) or ""


def _target_for(output, path: str, extension: str) -> str | None:
    """The output file of one input: ``{stem}`` replaced by its stem, or
    ``<folder>/<stem><ext>``; None when the batch writes to stdout."""
    from fkcore.errors import InputError

    if output is None:
        return None
    if path == "-":
        raise InputError("stdin has no file name to put in {stem} or a folder: name the output file", output)
    stem = Path(path).stem
    if stem in ("", ".", "..") or "/" in stem or os.sep in stem or "\0" in stem:
        raise InputError("its name gives no file name to put in {stem}", path)
    if "{stem}" in output:
        return output.replace("{stem}", stem)
    return str(Path(output) / (stem + extension))


def _refuse_collisions(paths, targets) -> None:
    from fkcore.errors import InputError

    first: dict[str, str] = {}
    for path, target in zip(paths, targets):
        if target is None:
            continue
        key = os.path.realpath(target)
        if key in first:
            raise InputError(f"{first[key]!r} and {path!r} would both write it (their names are the same)",
                             target)
        first[key] = path


def _refuse_relative(paths, output, args) -> None:
    """On a remote cluster, workers resolve names in folders of their own:
    what they read and write must be named from the root."""
    from fkcore.errors import InputError

    from .output import inputs_of

    if output not in (None, "-") and not os.path.isabs(output):
        raise InputError("a remote Dask cluster's workers need an absolute output path "
                         "(on a file system they all reach)", output)
    for name in paths + inputs_of(args):
        if name != "-" and not os.path.isabs(name):
            raise InputError("a remote Dask cluster's workers need absolute input paths "
                             "(on a file system they all reach)", name)


def _for_one(args, path: str, target: str | None):
    """A copy of the batch's options for one input: its path and output, no
    batch options of its own."""
    import argparse

    one = argparse.Namespace(**vars(args))
    one.hierarchy, one.from_list, one.glob, one.jobs = path, None, [], 1
    one.executor, one.scheduler = "local", None
    if target is not None:
        one.output = target
    return one


def _in_workers(tasks, jobs, on_result) -> None:
    """``on_result(_one(task))`` for each task, in input order, from ``jobs``
    forked workers, each given one file at a time. On any error or signal
    here the workers are sent SIGTERM and waited for: each removes its
    temporary files and exits, so nothing is renamed into place after fk has
    stopped."""
    import selectors

    workers: dict[int, _Worker] = {}
    waiting = list(range(len(tasks)))[::-1]          # popped from the end: input order
    done: dict[int, tuple] = {}
    selector = selectors.DefaultSelector()
    interrupted = True
    try:
        for _ in range(jobs):
            worker = _Worker.start(others=workers.values())
            workers[worker.results] = worker
            selector.register(worker.results, selectors.EVENT_READ)
            worker.give(waiting.pop(), tasks)
        for index in range(len(tasks)):
            while index not in done:
                for key, _ in selector.select():
                    worker = workers[key.fd]
                    message = worker.receive()
                    if message is None:             # killed (the OOM killer, a stray signal): that file failed
                        selector.unregister(key.fd)
                        del workers[key.fd]
                        done[worker.index] = worker.death(tasks)
                        if not waiting:
                            continue
                        worker = _Worker.start(others=workers.values())
                        workers[worker.results] = worker
                        selector.register(worker.results, selectors.EVENT_READ)
                    else:
                        finished, result = message
                        done[finished] = result
                    if waiting:
                        worker.give(waiting.pop(), tasks)
            on_result(done.pop(index))
        interrupted = False
    finally:
        for worker in workers.values():
            worker.stop(signal_first=interrupted)
        selector.close()


class _Worker:
    """A forked process running ``_one`` on the tasks sent down its pipe."""

    def __init__(self, pid: int, tasks: int, results: int):
        self.pid, self.tasks, self.results, self.index = pid, tasks, results, None

    @classmethod
    def start(cls, others) -> "_Worker":
        task_read, task_write = os.pipe()
        result_read, result_write = os.pipe()
        pid = os.fork()
        if pid == 0:                       # the worker: never returns into the parent's code
            code = 0
            try:
                for fd in [task_write, result_read] + [fd for w in others for fd in (w.tasks, w.results)]:
                    os.close(fd)           # the other workers' pipes end when the parent closes them
                _serve(task_read, result_write)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(task_read)
        os.close(result_write)
        return cls(pid, task_write, result_read)

    def give(self, index: int, tasks) -> None:
        self.index = index
        _send(self.tasks, (index, tasks[index]))

    def receive(self) -> tuple[int, tuple] | None:
        """(file index, result), or None when the worker died."""
        return _receive(self.results)

    def death(self, tasks) -> tuple[int, bytes, str]:
        """The result of the file a dead worker was running: failed, saying how."""
        import signal

        self.stop(signal_first=False)
        status = getattr(self, "status", 0)
        how = (f"killed by {signal.Signals(-status).name}" if status < 0 else f"exited {status}")
        options = tasks[self.index][1]
        output = getattr(options, "output", None)
        if output not in (None, "-"):
            # what it left half-written: its temporary files carry its pid
            for leftover in Path(output).parent.glob(f".*.{self.pid}.*"):
                with _suppress_os_errors():
                    leftover.unlink()
        return exitcodes.BAD_INPUT, b"", f"fk: error: {options.hierarchy}: the worker running it died ({how})\n"

    def stop(self, signal_first: bool) -> None:
        import signal

        if signal_first:
            with _suppress_os_errors():
                os.kill(self.pid, signal.SIGTERM)
        for fd in (self.tasks, self.results):
            with _suppress_os_errors():
                os.close(fd)           # a worker waiting for a task reads EOF and exits
        with _suppress_os_errors():
            _, status = os.waitpid(self.pid, 0)
            self.status = os.waitstatus_to_exitcode(status)


def _serve(tasks: int, results: int) -> None:
    _start_worker()
    while (message := _receive(tasks)) is not None:
        index, task = message
        _send(results, (index, _one(task)))


def _send(fd: int, value) -> None:
    import pickle

    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    data = len(data).to_bytes(8, "little") + data
    while data:
        data = data[os.write(fd, data):]


def _receive(fd: int):
    """The next value sent down ``fd``, or None at its end."""
    import pickle

    header = _read_exactly(fd, 8)
    if header is None:
        return None
    body = _read_exactly(fd, int.from_bytes(header, "little"))
    return None if body is None else pickle.loads(body)


def _read_exactly(fd: int, n: int) -> bytes | None:
    parts, left = [], n
    while left:
        chunk = os.read(fd, min(left, 1 << 20))
        if not chunk:
            return None
        parts.append(chunk)
        left -= len(chunk)
    return b"".join(parts)


def _suppress_os_errors():
    import contextlib

    return contextlib.suppress(OSError)


def _start_worker() -> None:
    """A worker keeps fk's signal handlers (forked with it); between files it
    is idle, and a signal then ends it at once."""
    from . import signals

    global _in_worker
    _in_worker = True
    signals.worker_idle = True


_in_worker = False


def _one(task) -> tuple[int, bytes, str]:
    """Run one input's command (``task``: its module's name and options) in
    this process, capturing what it prints (stdout as bytes: tables and
    documents are written to its binary buffer); in a worker that a signal
    interrupted, exit once the command has cleaned up."""
    import contextlib
    import importlib
    import io

    from . import signals
    from .running import run_command

    module_name, args = task
    module = importlib.import_module(module_name)
    out, err = io.BytesIO(), io.StringIO()
    text_out = io.TextIOWrapper(out, encoding="utf-8", write_through=True)
    signals.worker_idle = False
    try:
        with contextlib.redirect_stdout(text_out), contextlib.redirect_stderr(err):
            code = run_command(module.run, args)
        text_out.flush()
        printed = out.getvalue()
    except KeyboardInterrupt:
        if _in_worker:
            os._exit(128 + (signals.received or 2))
        raise
    finally:
        signals.worker_idle = _in_worker
    return code, printed, err.getvalue()


def joined_output(command: str, args, paths, outputs: list[bytes]) -> bytes:
    """What a batch writes to stdout: one table with a leading ``file`` column
    (fk pose), one JSON array or JSON Lines (fk info --json), else each
    file's output in turn. ``outputs`` are the files' outputs, in input
    order; failed files have none."""
    fmt = getattr(args, "format", None)
    if command == "info" and getattr(args, "json", False) or fmt in ("json", "jsonl"):
        return _joined_json(paths, outputs, lines=fmt == "jsonl")
    if command == "pose":
        return _joined_tables(paths, outputs, b"\t" if fmt == "tsv" else b",")
    return b"\n".join(out for out in outputs if out)      # fk info's trees, a blank line apart


def _joined_json(paths, outputs, lines: bool) -> bytes:
    """Each file's document (or JSON Lines rows) with ``"file"`` first."""
    import json

    documents = []
    for path, out in zip(paths, outputs):
        cell = json.dumps(path).encode()
        if lines:        # rows as fk writes them: compact
            documents += [b'{"file":' + cell + (b"," + row[1:] if row.strip() != b"{}" else b"}")
                          for row in out.splitlines() if row.strip()]
        elif out.strip():    # documents as fk writes them: indented by two
            doc = out.strip()
            documents.append(b'{\n  "file": ' + cell + (b"," + doc[1:] if doc != b"{}" else b"\n}"))
    if lines:
        return b"".join(d + b"\n" for d in documents)
    return b"[" + b",\n".join(documents) + b"]\n"


def _joined_tables(paths, outputs, sep: bytes) -> bytes:
    """One CSV/TSV table of the files' tables, a ``file`` column first. Files
    of other formats have other columns (glTF's node, USD's short_name, a
    time): the joined header is their union in order of appearance, cells a
    file lacks left empty."""
    import csv
    import io

    tables = [(path, out) for path, out in zip(paths, outputs) if out]
    if not tables:
        return b""
    headers = [out.split(b"\n", 1)[0] for _, out in tables]
    delimiter = sep.decode()
    plain = not any(b'"' in out for _, out in tables)      # no quoted cell: a newline ends a row
    if plain and all(h == headers[0] for h in headers):   # the common case: rows pass through as they are
        parts = [b"file" + sep + headers[0] + b"\n"]
        for path, out in tables:
            prefix = _cell(path, delimiter) + sep
            body = out.split(b"\n", 1)[1] if b"\n" in out else b""
            parts += [prefix + row + b"\n" for row in body.split(b"\n") if row]
        return b"".join(parts)
    columns: list[str] = []
    parsed = []
    for path, out in tables:
        rows = list(csv.reader(io.StringIO(out.decode("utf-8")), delimiter=delimiter))
        columns += [c for c in rows[0] if c not in columns]
        parsed.append((path, rows))
    text = io.StringIO()
    writer = csv.writer(text, delimiter=delimiter, lineterminator="\n")
    writer.writerow(["file", *columns])
    for path, rows in parsed:
        where = {c: k for k, c in enumerate(rows[0])}
        for row in rows[1:]:
            writer.writerow([path, *(row[where[c]] if c in where else "" for c in columns)])
    return text.getvalue().encode("utf-8")


def _cell(value: str, delimiter: str) -> bytes:
    import csv
    import io

    text = io.StringIO()
    csv.writer(text, delimiter=delimiter, lineterminator="").writerow([value])
    return text.getvalue().encode("utf-8")


class _Progress:
    """A one-line progress bar on stderr, for terminals only."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled, self.count, self.start = total, enabled, 0, time.perf_counter()

    def step(self) -> None:
        self.count += 1
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        rate = self.count / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.count) / rate if rate > 0 else 0.0
        width = 30
        filled = int(width * self.count / self.total)
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.count}/{self.total} files, "
                         f"{rate:.1f} files/s, {left:.0f} s left ")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
