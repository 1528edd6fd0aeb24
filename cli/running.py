"""The one place errors become messages and exit codes: every command runs
through ``run_command``, whether fk runs it or batch and check do."""

from __future__ import annotations

import sys

from fkcore.errors import Interrupted

from . import exitcodes, signals


def apply_limits(args) -> None:
    """Set fkcore's limits from the --max-* options given (on the defaults,
    for a command of its own; a command run inside batch or check keeps the
    outer one's)."""
    from fkcore.errors import InputError
    from fkcore.limits import LIMITS, OPTIONS, Limits

    if _depth == 1:
        for field in OPTIONS:
            setattr(LIMITS, field, getattr(Limits(), field))
    for field, option in OPTIONS.items():
        value = getattr(args, f"limit_{field}", None)
        if value is not None:
            if value < 1:
                raise InputError(f"must be a positive whole number, got {value}", option)
            setattr(LIMITS, field, value)


def run_command(run, args) -> int:
    """``run(args)`` with every error turned into one line and an exit code.
    ``--debug`` prints the traceback before that line; the code stays."""
    from fkcore.errors import InputError
    from fkcore.files import forget_inputs
    from fkcore.output import remove_pending

    global _depth
    forget_inputs()
    _depth += 1
    try:
        apply_limits(args)
        code = int(run(args) or exitcodes.OK)
        if signals.unwinding and signals.received is not None:
            raise Interrupted(signals.received)     # its exception was raised, and a library swallowed it
        return code
    except InputError as err:
        _traceback_if(args.debug)
        # an error found computing on the hierarchy (an overflow) names no
        # file of its own: it is the hierarchy's
        hierarchy = getattr(args, "hierarchy", None)
        source = err.source or (hierarchy if isinstance(hierarchy, str) else None)
        where = f"{source}: " if source else ""
        error_line(f"fk: error: {where}{err.message}")
        return exitcodes.BAD_INPUT
    except BrokenPipeError:
        # The reader went away (``fk pose ... | head``): not an error of ours,
        # but a comparison's verdict stands (fk diff A B | head -1)
        silence_stdout()
        return getattr(args, "verdict", exitcodes.OK)
    except KeyboardInterrupt as err:       # Ctrl-C, or SIGTERM/SIGHUP (see entry)
        if _depth > 1:
            remove_pending()
            raise                          # a command run by another (batch, check): stop that one too
        return interrupted(err)
    except Exception as err:  # noqa: BLE001 - the one place that reports bugs
        if signals.received is not None:   # a library's cleanup failed under a signal's exception
            if _depth > 1:
                remove_pending()
                raise Interrupted(signals.received) from None
            return interrupted(Interrupted(signals.received))
        _traceback_if(args.debug)
        error_line(f"fk: internal error: {type(err).__name__}: {err} "
                    "(run again with --debug for a traceback)")
        return exitcodes.INTERNAL
    finally:
        _depth -= 1


_depth = 0          # commands running in this process: batch and check run others inside


def interrupted(err: KeyboardInterrupt) -> int:
    """Clean up after a signal; say so; the exit code 128+n."""
    number = signals.clean_up(err)
    error_line(f"fk: interrupted ({signals.HANDLED.get(number, number)})")
    return 128 + number


def _traceback_if(debug: bool) -> None:
    if debug:
        import traceback

        traceback.print_exc()


def error_line(text: str) -> None:
    """One line on stderr, whatever the text holds (a lone surrogate in a
    name must not turn an error report into a crash)."""
    line = " ".join(text.splitlines()) + "\n"
    stream = getattr(sys.stderr, "buffer", None)
    if stream is not None:
        sys.stderr.flush()
        stream.write(line.encode("utf-8", "backslashreplace"))
        stream.flush()
    else:
        sys.stderr.write(line.encode("utf-8", "backslashreplace").decode("utf-8"))


def silence_stdout() -> None:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass
