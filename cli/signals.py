"""Termination signals: SIGINT, SIGTERM and SIGHUP unwind as Ctrl-C does.

The handler raises ``Interrupted`` where the program is, so every with-block
cleans up (temporary files and folders, batch workers), and the command
line exits with 128+n. Three refinements, each for a case seen:

- inside an import (pxr's C++ start-up catches exceptions and goes on) the
  exception waits: a timer retries until the import is done, and no output
  is committed meanwhile (``fkcore.output.STOP_SIGNAL``);
- a second signal while fk cleans up removes the temporary files and exits
  at once;
- a batch worker waiting for its next file exits at once.
"""

from __future__ import annotations

import os
import signal

from fkcore.errors import Interrupted

HANDLED = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM", signal.SIGHUP: "SIGHUP"}
RETRY_SECONDS = 0.02

received: int | None = None      # the signal that interrupted this process, if one did
unwinding = False                # its exception is on its way up
worker_idle = False              # a batch worker between files


def install() -> None:
    """Handle the three signals in this process (the command line's only:
    library users and tests keep their own)."""
    for number in HANDLED:
        signal.signal(number, _interrupted)
    signal.signal(signal.SIGALRM, _retry)


def stop(signum: int):
    """Raise the signal's Interrupted, once: no retry fires after it, and
    nothing is committed after it (``fkcore.output.STOP_SIGNAL``), should a
    library swallow the exception (trimesh's loaders catch BaseException):
    ``running.run_command`` then ends the command as interrupted."""
    global unwinding
    from fkcore import output

    unwinding = True
    output.STOP_SIGNAL = signum
    cancel_retry()
    raise Interrupted(signum)


def clean_up(err: KeyboardInterrupt) -> int:
    """Remove what is pending after an interruption (raised here or by the
    output module); the signal's number."""
    from fkcore import output

    global unwinding
    unwinding = True
    cancel_retry()
    output.remove_pending()
    unwinding = False
    return getattr(err, "signum", int(signal.SIGINT))


def cancel_retry() -> None:
    signal.setitimer(signal.ITIMER_REAL, 0)


def _interrupted(signum, frame):
    global received
    from fkcore import output

    if unwinding or worker_idle:
        output.remove_pending()
        os._exit(128 + signum)
    received = signum
    if _importing(frame):
        output.STOP_SIGNAL = signum
        signal.setitimer(signal.ITIMER_REAL, RETRY_SECONDS)
        return
    stop(signum)


def _retry(signum, frame):
    if received is not None and not unwinding:
        _interrupted(received, frame)


def _importing(frame) -> bool:
    """Whether ``frame`` runs inside an import."""
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False
