"""``fk``: forward kinematics for joint hierarchies, on a matrix stack.

Subcommands are registered in COMMANDS and imported only when chosen, so
``fk --help`` and ``fk pose x.json`` load nothing they do not use. This is
the one place that turns errors into messages and exit codes.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import exitcodes

# name -> (module, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "pose": ("cli.pose", "compute joint positions for angle sets: write the joint coordinate table"),
    "mesh": ("cli.mesh", "write the posed mesh: skinned and rigid meshes moved by their joints"),
    "plot": ("cli.plot", "draw skeletons to PNG: views, onion skins, contact sheets, joint traces"),
    "convert": ("cli.convert", "convert hierarchies and their animation between JSON, glTF and USD"),
    "diff": ("cli.diff", "compare two joint tables, meshes or images within tolerances (exit 1 when they differ)"),
    "check": ("cli.check", "run a regression suite from a manifest: commands, expected files, tolerances"),
    "info": ("cli.info", "describe a hierarchy: the joint tree, channels, roots and end effectors"),
}


def _version() -> str:
    from fkcore import __version__

    return __version__


def _top_help() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = [
        "usage: fk [--version] [--debug] <command> [options] HIERARCHY ...",
        "",
        "Forward kinematics on a matrix stack: joint hierarchies (JSON, glTF 2.0,",
        "USD) and angle sets in; joint tables, posed meshes and converted files out.",
        "",
        "commands:",
        *(f"  {name:<{width}}  {summary}" for name, (_, summary) in COMMANDS.items()),
        "",
        "options:",
        "  -h, --help   show this help (fk <command> --help: that command's options)",
        "  --version    print the version",
        "  --debug      show a traceback on errors",
        "",
        "exit codes:",
        *(f"  {code}  {text}" for code, text in exitcodes.DESCRIPTIONS),
    ]
    return "\n".join(lines) + "\n"


def build_parser(name: str) -> tuple[argparse.ArgumentParser, object]:
    """The parser of one subcommand, and its module."""
    module = importlib.import_module(COMMANDS[name][0])
    parser = argparse.ArgumentParser(
        prog=f"fk {name}",
        description=module.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    module.add_arguments(parser)
    add_limits(parser)
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    return parser, module


def add_limits(parser: argparse.ArgumentParser) -> None:
    from fkcore.limits import LIMITS, OPTIONS

    group = parser.add_argument_group("limits (what one input may ask of fk; raise them for big jobs)")
    helps = {"input_mib": "MiB of one input file or stream read whole", "frames": "frames posed or drawn at once",
             "elements": "vertices, points or array elements in one mesh or accessor",
             "pixels": "pixels one plot draws (every frame of a GIF)"}
    for field, option in OPTIONS.items():
        group.add_argument(option, type=int, metavar="N", dest=f"limit_{field}",
                           help=f"{helps[field]} (default {getattr(LIMITS, field):,})")


def apply_limits(args) -> None:
    """Set fkcore's limits from the --max-* options given."""
    from fkcore.errors import InputError
    from fkcore.limits import LIMITS, OPTIONS

    for field, option in OPTIONS.items():
        value = getattr(args, f"limit_{field}", None)
        if value is not None:
            if value < 1:
                raise InputError(f"must be a positive whole number, got {value}", option)
            setattr(LIMITS, field, value)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    front = [a for a in argv[: _command_position(argv)]]
    if not argv or "-h" in front or "--help" in front:
        sys.stdout.write(_top_help())
        return exitcodes.OK if argv else exitcodes.BAD_INPUT
    if "--version" in front:
        sys.stdout.write(f"fk {_version()}\n")
        return exitcodes.OK
    position = _command_position(argv)
    if position >= len(argv):
        return _usage_error(f"no command given (choose from {', '.join(COMMANDS)})")
    name = argv[position]
    if name not in COMMANDS:
        from fkcore.skeleton import did_you_mean

        return _usage_error(f"unknown command {name!r}{did_you_mean(name, COMMANDS)} "
                            f"(choose from {', '.join(COMMANDS)})")
    unknown_front = [a for a in front if a != "--debug"]
    if unknown_front:
        return _usage_error(f"unknown option {unknown_front[0]!r} before the command")
    parser, module = build_parser(name)
    rest = argv[position + 1:]
    args = parser.parse_args(rest)
    args.debug = args.debug or debug
    from fkcore import diagnostics

    diagnostics.SHOW_LIBRARY_OUTPUT = args.debug      # libraries' own messages: only with --debug
    if isinstance(getattr(args, "hierarchy", None), list):
        from . import batch

        if not args.hierarchy and not args.from_list and not args.glob:
            parser.error("the following arguments are required: HIERARCHY (or --from-list, --glob)")
        if batch.is_batch(args):
            per_file = batch.command_line_without_inputs(rest, args)
            return _run(lambda a: batch.run(name, a, per_file), args)
        args.hierarchy = args.hierarchy[0]
    return _run(module.run, args)


def _command_position(argv: list[str]) -> int:
    for i, arg in enumerate(argv):
        if not arg.startswith("-"):
            return i
    return len(argv)


def _usage_error(message: str) -> int:
    sys.stderr.write(f"usage: fk [--version] [--debug] <command> ...\nfk: error: {message}\n")
    return exitcodes.BAD_INPUT


def _run(run, args) -> int:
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
        return int(run(args) or exitcodes.OK)
    except InputError as err:
        _traceback_if(args.debug)
        # an error found computing on the hierarchy (an overflow) names no
        # file of its own: it is the hierarchy's
        hierarchy = getattr(args, "hierarchy", None)
        source = err.source or (hierarchy if isinstance(hierarchy, str) else None)
        where = f"{source}: " if source else ""
        _error_line(f"fk: error: {where}{err}")
        return exitcodes.BAD_INPUT
    except BrokenPipeError:
        # The reader went away (``fk pose ... | head``): not an error of ours.
        _silence_stdout()
        return exitcodes.OK
    except KeyboardInterrupt as err:       # Ctrl-C, or SIGTERM/SIGHUP (see entry)
        remove_pending()
        if _depth > 1:
            raise                          # a command run by another (batch, check): stop that one too
        number = getattr(err, "signum", signal_numbers()["SIGINT"])
        _error_line(f"fk: interrupted ({signal_names().get(number, number)})")
        return 128 + number
    except Exception as err:  # noqa: BLE001 - the one place that reports bugs
        _traceback_if(args.debug)
        _error_line(f"fk: internal error: {type(err).__name__}: {err} "
                    "(run again with --debug for a traceback)")
        return exitcodes.INTERNAL
    finally:
        _depth -= 1


_depth = 0          # commands running in this process: batch and check run others inside


def _traceback_if(debug: bool) -> None:
    if debug:
        import traceback

        traceback.print_exc()


def _error_line(text: str) -> None:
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


class Interrupted(KeyboardInterrupt):
    """A termination signal, raised where the program is so that every
    with-block cleans up (temporary files and folders, worker processes)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


# the signal that interrupted this process, if one did (a batch worker exits on it)
received: int | None = None


def signal_numbers() -> dict[str, int]:
    import signal

    return {name: int(getattr(signal, name)) for name in ("SIGINT", "SIGTERM", "SIGHUP")}


def signal_names() -> dict[int, str]:
    return {number: name for name, number in signal_numbers().items()}


def handle_signals() -> None:
    """SIGINT, SIGTERM and SIGHUP unwind as Ctrl-C does: cleanup, exit 128+n."""
    import signal

    def interrupted(signum, frame):
        global received
        received = signum
        raise Interrupted(signum)

    for number in signal_numbers().values():
        signal.signal(number, interrupted)


def _silence_stdout() -> None:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass


def entry() -> None:
    handle_signals()
    sys.exit(main())


if __name__ == "__main__":
    # run as cli.main, not __main__: batch and check import cli.main, and the
    # state here (commands running, the signal received) must be one module's
    from cli.main import entry as _entry

    _entry()
