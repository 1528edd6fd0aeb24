"""Running a batch's files on Dask's distributed scheduler (--executor dask).

Each file is one task: ``(module name, options)``, the same picklable pair
the local workers get, run on a Dask worker through ``batch._one`` (so
through ``running.run_command``, with fk's limits from the options) and
returning ``(code, stdout bytes, stderr text)``. Workers write their
outputs themselves, through ``fkcore.output``'s whole-or-nothing writer, to
paths they must all reach (a shared file system). Results come back to this
process, which joins stdout and reports failures exactly as a local batch
does.

``dask[distributed]`` is optional: it is imported only here, and only when
``--executor dask`` is asked for.

Interruption: on Ctrl-C (or SIGTERM/SIGHUP) a batch-wide Dask ``Event``
is set and the tasks not yet running are cancelled. A task still running
sees the event within ``WATCH_SECONDS``: it sets ``fkcore.output.STOP_SIGNAL``
(nothing more is renamed into place) and raises Ctrl-C's exception in the
task's thread, so the command stops where it is and removes its temporary
files, as under a signal. fk waits for those tasks (``STOP_WAIT_SECONDS`` at
most) before it exits.
"""

from __future__ import annotations

import os
import signal
import threading

from fkcore.errors import Interrupted

# how long, after an interruption, fk waits for running tasks to stop
STOP_WAIT_SECONDS = 10.0
# how often a running task looks whether the batch was interrupted
WATCH_SECONDS = 0.2


def load_distributed():
    """The ``distributed`` package, or one clear line when it is missing."""
    from fkcore.errors import InputError

    try:
        import distributed
    except ImportError:
        raise InputError("needs Dask's distributed scheduler: pip install 'fkstack[dask]'",
                         "--executor dask") from None
    return distributed


def scheduler_address(args) -> str | None:
    """--scheduler, else $DASK_SCHEDULER_ADDRESS; None: a local cluster."""
    return getattr(args, "scheduler", None) or os.environ.get("DASK_SCHEDULER_ADDRESS") or None


def run_tasks(tasks, address: str | None, workers: int, on_done) -> list[tuple[int, bytes, str]]:
    """Every task's result, in input order, computed on the cluster at
    ``address`` (None: a local cluster of ``workers`` processes for this
    run); ``on_done()`` after each task that completes, in any order."""
    distributed = load_distributed()
    import logging
    import uuid
    import warnings

    _quiet(logging)
    cluster = None
    client = None
    futures = []
    stop = None
    finished = False
    try:
        if address is None:
            with warnings.catch_warnings(), _terminal_signals_ignored():
                warnings.simplefilter("ignore")       # its notes (a port in use) are not fk's to print
                cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                                   dashboard_address=":0", scheduler_kwargs={"dashboard": False},
                                                   worker_dashboard_address=None, silence_logs=logging.CRITICAL)
            client = distributed.Client(cluster)
        else:
            try:
                client = distributed.Client(address, timeout=_connect_timeout())
            except (OSError, TimeoutError) as err:
                from fkcore.errors import InputError

                raise InputError(f"cannot reach the Dask scheduler ({err})", address) from None
        name = f"fk-batch-{uuid.uuid4().hex}"
        stop = distributed.Event(name, client=client)
        futures = [client.submit(run_remote, task, name, key=f"{name}-{k}", pure=False, retries=0)
                   for k, task in enumerate(tasks)]
        index = {future.key: k for k, future in enumerate(futures)}
        results: list[tuple | None] = [None] * len(tasks)
        # results gathered as they come, in the client's own thread: no round trip each
        for future, result in distributed.as_completed(futures, with_results=True, raise_errors=False):
            k = index[future.key]
            results[k] = _result(future, result, tasks[k])
            on_done()
        finished = True
        return results
    finally:
        worker_pids = set()
        if not finished and client is not None:
            _stop(client, futures, stop)
            if cluster is not None:
                worker_pids = _worker_pids(client)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
            # a task still writing when its worker is stopped leaves its
            # temporary file: the workers are gone now, so none is in use
            remove_temporaries_of({os.path.dirname(os.path.realpath(task[1].output)) for task in tasks
                                   if getattr(task[1], "output", None) not in (None, "-")}, worker_pids)


def _result(future, result, task) -> tuple[int, bytes, str]:
    """A task's result; a task that did not return one (its worker lost,
    an error around the command) failed its file, saying how."""
    from . import exitcodes

    if future.status == "finished" and isinstance(result, tuple):
        return result
    err = result if isinstance(result, BaseException) else None
    how = f"{type(err).__name__}: {err}".strip().rstrip(":") if err is not None else future.status
    return exitcodes.BAD_INPUT, b"", f"fk: error: {task[1].hierarchy}: the Dask task running it failed ({how})\n"


def _worker_pids(client) -> set[int]:
    """The process ids of the cluster's workers (none when they do not answer)."""
    import contextlib

    with contextlib.suppress(Exception):
        return set(client.run(os.getpid, timeout=STOP_WAIT_SECONDS).values())
    return set()


def remove_temporaries_of(folders, pids) -> None:
    """Remove the temporary files fk's whole-or-nothing writer made in
    ``folders`` from the processes ``pids`` (``.NAME.PID.HEX.tmp``, see
    fkcore.output): those of a local cluster's workers that were stopped
    mid-write. Another process's temporary file is never touched."""
    import contextlib

    from fkcore.output import temporary_of

    if not pids:
        return
    for folder in folders:
        with contextlib.suppress(OSError):
            for name in os.listdir(folder):
                if temporary_of(name) in pids:
                    with contextlib.suppress(OSError):
                        os.unlink(os.path.join(folder, name))


def _stop(client, futures, stop) -> None:
    """Tell what runs to stop, cancel what has not started, and wait a while
    for the running tasks to end (a cancelled future is done at once here,
    while its task may still run on its worker)."""
    import contextlib

    import distributed

    with contextlib.suppress(Exception):
        if stop is not None:
            stop.set()
    running: set = set()
    with contextlib.suppress(Exception):
        running = {key for keys in client.processing().values() for key in keys}
    waiting = [f for f in futures if f.key in running]
    with contextlib.suppress(Exception):
        client.cancel([f for f in futures if f.key not in running])
    with contextlib.suppress(Exception):
        distributed.wait(waiting, timeout=STOP_WAIT_SECONDS)
    with contextlib.suppress(Exception):
        client.cancel(waiting)


def _terminal_signals_ignored():
    """While the local cluster starts: its processes are born ignoring
    Ctrl-C and SIGHUP (a terminal sends them to the whole process group), so
    that fk alone handles them, stopping the tasks and then the cluster in
    order. fk ignores them too meanwhile: the start-up, a second or two."""
    import contextlib

    @contextlib.contextmanager
    def ignored():
        chosen = (signal.SIGINT, signal.SIGHUP)
        previous = {number: signal.signal(number, signal.SIG_IGN) for number in chosen}
        try:
            yield
        finally:
            for number, handler in previous.items():
                signal.signal(number, handler)

    return ignored()


_DASK_LOGGERS = ("distributed", "dask", "tornado", "bokeh")


def _connect_timeout() -> str:
    """Dask's own connect timeout when the user set one in the environment
    (DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT); else 5 s, not Dask's 30: a
    mistyped address should not hold a shell for half a minute."""
    return os.environ.get("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT") or "5s"


def _quiet(logging) -> None:
    """Dask's own log lines (connections, cluster start-up, a key it
    reschedules as Ctrl-C stops the batch) stay out of fk's stderr, which is
    for its own messages: fk reports a failed task itself, one line per
    file. Dask's config gives some child loggers (``distributed.client``)
    their own level and handler, so each one is set, not only the parents."""
    quiet = logging.CRITICAL
    for name, logger in list(logging.root.manager.loggerDict.items()):
        if isinstance(logger, logging.Logger) and name.split(".")[0] in _DASK_LOGGERS:
            logger.setLevel(quiet)
    for name in _DASK_LOGGERS:
        logging.getLogger(name).setLevel(quiet)


# fk's state (limits, the inputs read, the output's pending files, the
# captured streams) is one per process: a worker with several threads runs
# fk's tasks one at a time
_ONE_AT_A_TIME = threading.Lock()


class _Stopped(Interrupted):
    """Raised in a task's thread when its batch is interrupted: fk's
    commands clean up as for Ctrl-C."""

    def __init__(self):
        super().__init__(int(signal.SIGINT))


def run_remote(task, stop_name: str) -> tuple[int, bytes, str]:
    """On a Dask worker: run one file's command as a local batch worker does
    (``batch._one``), stopped where it is if the batch is interrupted."""
    import distributed

    from fkcore import output

    from . import batch

    stop = distributed.Event(stop_name, client=distributed.get_client())   # asked from the watcher's thread
    with _ONE_AT_A_TIME:
        state = {"done": False, "lock": threading.Lock(), "thread": threading.get_ident(),
                 "ended": threading.Event()}
        watcher = threading.Thread(target=_watch, args=(stop, state), daemon=True)
        watcher.start()
        try:
            try:
                return batch._one(task)
            finally:
                with state["lock"]:
                    state["done"] = True
                state["ended"].set()
        except _Stopped:
            return 128 + int(signal.SIGINT), b"", ""
        finally:
            watcher.join()
            output.STOP_SIGNAL = None
            output.remove_pending()


def _watch(stop, state) -> None:
    """Until the task is done: when the batch's ``stop`` is set, commit
    nothing more, and interrupt the task where it is."""
    import ctypes

    from fkcore import output

    while not state["ended"].wait(WATCH_SECONDS):
        try:
            stopped = stop.is_set()
        except Exception:  # noqa: BLE001 - the scheduler unreachable a moment: ask again
            continue
        if stopped:
            with state["lock"]:
                if not state["done"]:
                    output.STOP_SIGNAL = int(signal.SIGINT)
                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(state["thread"]),
                                                               ctypes.py_object(_Stopped))
            return
