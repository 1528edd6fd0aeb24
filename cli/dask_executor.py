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

Interruption: on Ctrl-C (or SIGTERM/SIGHUP) the queued tasks are cancelled
and a batch-wide Dask ``Event`` is set; a task still running sees it within
a moment and sets ``fkcore.output.STOP_SIGNAL``, so nothing more it writes
is renamed into place and its temporary files are removed. fk waits a
little for those tasks to end before it exits.
"""

from __future__ import annotations

import os
import threading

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

    _quiet(logging)
    cluster = None
    client = None
    futures = []
    stop = None
    finished = False
    try:
        if address is None:
            cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                               dashboard_address=None, silence_logs=logging.ERROR)
            client = distributed.Client(cluster)
        else:
            try:
                client = distributed.Client(address, timeout="10s")
            except (OSError, TimeoutError) as err:
                from fkcore.errors import InputError

                raise InputError(f"cannot reach the Dask scheduler ({err})", address) from None
        name = f"fk-batch-{uuid.uuid4().hex}"
        stop = distributed.Event(name, client=client)
        futures = [client.submit(run_remote, task, name, key=f"{name}-{k}", pure=False, retries=0)
                   for k, task in enumerate(tasks)]
        index = {future.key: k for k, future in enumerate(futures)}
        results: list[tuple | None] = [None] * len(tasks)
        for future in distributed.as_completed(futures):
            k = index[future.key]
            results[k] = _result(future, tasks[k])
            on_done()
        finished = True
        return results
    finally:
        if not finished and client is not None:
            _stop(client, futures, stop)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _result(future, task) -> tuple[int, bytes, str]:
    from . import exitcodes

    try:
        return future.result()
    except Exception as err:  # noqa: BLE001 - a worker lost, a task that could not run: that file failed
        how = f"{type(err).__name__}: {err}".strip().rstrip(":")
        return exitcodes.BAD_INPUT, b"", f"fk: error: {task[1].hierarchy}: the Dask task running it failed ({how})\n"


def _stop(client, futures, stop) -> None:
    """Cancel what is queued, tell what runs to stop, and wait for it a while."""
    import contextlib

    with contextlib.suppress(Exception):
        if stop is not None:
            stop.set()
    with contextlib.suppress(Exception):
        client.cancel(futures)
    with contextlib.suppress(Exception):
        import distributed

        distributed.wait(futures, timeout=STOP_WAIT_SECONDS)


def _quiet(logging) -> None:
    """Dask's own log lines (connections, cluster start-up) stay out of
    fk's stderr, which is for its own messages."""
    for name in ("distributed", "dask"):
        logging.getLogger(name).setLevel(logging.ERROR)


# fk's state (limits, the inputs read, the output's pending files, the
# captured streams) is one per process: a worker with several threads runs
# fk's tasks one at a time
_ONE_AT_A_TIME = threading.Lock()


def run_remote(task, stop_name: str) -> tuple[int, bytes, str]:
    """On a Dask worker: run one file's command as a local batch worker does
    (``batch._one``), unless the batch was interrupted meanwhile."""
    import distributed

    from fkcore import output

    from . import batch

    stop = distributed.Event(stop_name)
    with _ONE_AT_A_TIME:
        done = threading.Event()
        watcher = threading.Thread(target=_watch, args=(stop, done), daemon=True)
        watcher.start()
        try:
            return batch._one(task)
        finally:
            done.set()
            watcher.join()
            output.STOP_SIGNAL = None
            output.remove_pending()


def _watch(stop, done: threading.Event) -> None:
    """Until ``done``: when the batch's ``stop`` is set, commit nothing more."""
    import signal

    from fkcore import output

    while not done.wait(WATCH_SECONDS):
        try:
            if stop.is_set():
                output.STOP_SIGNAL = int(signal.SIGINT)
                return
        except Exception:  # noqa: BLE001 - the scheduler gone: the task's result is lost anyway
            output.STOP_SIGNAL = int(signal.SIGINT)
            return
