"""``fk``: forward kinematics for joint hierarchies, on a matrix stack.

Subcommands are registered in COMMANDS and imported only when chosen, so
``fk --help`` and ``fk pose x.json`` load nothing they do not use. This is
the one place that turns errors into messages and exit codes.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from fkcore.errors import Interrupted

from . import exitcodes, signals

# name -> (module, relative to this package, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "pose": (".pose", "compute joint positions for angle sets: write the joint coordinate table"),
    "mesh": (".mesh", "write the posed mesh: skinned and rigid meshes moved by their joints"),
    "plot": (".plot", "draw skeletons to PNG: views, onion skins, contact sheets, joint traces"),
    "convert": (".convert", "convert hierarchies and their animation between JSON, glTF and USD"),
    "diff": (".diff", "compare two joint tables, meshes or images within tolerances (exit 1 when they differ)"),
    "check": (".check", "run a regression suite from a manifest: commands, expected files, tolerances"),
    "info": (".info", "describe a hierarchy: the joint tree, channels, roots and end effectors"),
    "help": (".help", "show the help of fk or of one command (fk help pose)"),
    "completion": (".completion", "print shell completion for bash, zsh or fish (eval \"$(fk completion bash)\")"),
}


def _version() -> str:
    from fkcore import __version__

    return __version__


def _top_help() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = [
        "usage: fk [-V] [--debug] <command> [options] HIERARCHY ...",
        "",
        "Forward kinematics on a matrix stack: joint hierarchies (JSON, glTF 2.0,",
        "USD) and angle sets in; joint tables, posed meshes and converted files out.",
        "",
        "commands:",
        *(f"  {name:<{width}}  {summary}" for name, (_, summary) in COMMANDS.items()),
        "",
        "options:",
        "  -h, --help     show this help (fk help COMMAND, or fk COMMAND --help: its options)",
        "  -V, --version  print the version",
        "  --debug        show a traceback on errors",
        "",
        "exit codes:",
        *(f"  {code!s:<5}  {text}" for code, text in exitcodes.DESCRIPTIONS),
    ]
    return "\n".join(lines) + "\n"


class UsageError(Exception):
    """A command line argparse could not take: one error line, exit 2."""


class Parser(argparse.ArgumentParser):
    """argparse as scripts want it: no abbreviated options (``--column``
    must not quietly mean ``--columns``), and errors as one line with a
    did-you-mean instead of the usage block."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        raise UsageError(f"{_plain(message, self)}; 'fk {self.prog.split()[-1]} --help' lists the options")


def _plain(message: str, parser: argparse.ArgumentParser) -> str:
    """argparse's message, put the way fk says things: the option first,
    unknown options with a did-you-mean."""
    from fkcore.skeleton import did_you_mean

    if message.startswith("unrecognized arguments: "):
        words = message[len("unrecognized arguments: "):].split()
        options = [w for w in words if w.startswith("-")]
        if options:
            known = [o for action in parser._actions for o in action.option_strings]
            name = options[0].split("=", 1)[0]
            return f"{name}: unknown option{did_you_mean(name, known)}"
        return f"{words[0]}: unexpected argument"
    if message.startswith("argument "):
        head, _, rest = message[len("argument "):].partition(": ")
        return f"{head.split('/')[-1]}: {rest}"
    return message


def build_parser(name: str) -> tuple[argparse.ArgumentParser, object]:
    """The parser of one subcommand, and its module."""
    module = importlib.import_module(COMMANDS[name][0], __package__)
    parser = Parser(prog=f"fk {name}", description=module.__doc__)
    configure(parser, module)
    return parser, module


def configure(parser: argparse.ArgumentParser, module) -> None:
    """A subcommand's options: its own, then the limits and --debug."""
    module.add_arguments(parser)
    if getattr(module, "TAKES_LIMITS", True):
        add_limits(parser)
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")


def full_parser() -> argparse.ArgumentParser:
    """Every subcommand in one parser, for shell completion and the man page
    (fk itself builds only the chosen command's parser: fast start-up)."""
    parser = Parser(prog="fk", description="forward kinematics on a matrix stack: joint hierarchies (JSON, glTF 2.0, "
                                           "USD) and angle sets in; joint tables, posed meshes, plots and converted "
                                           "files out")
    parser.add_argument("-V", "--version", action="store_true", help="print the version")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, summary) in COMMANDS.items():
        module = importlib.import_module(module_name, __package__)
        configure(commands.add_parser(name, help=summary, description=module.__doc__,
                                      formatter_class=argparse.RawDescriptionHelpFormatter), module)
    return parser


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


def main(argv: list[str] | None = None) -> int:
    if argv is None and "_ARGCOMPLETE" in __import__("os").environ:      # the shell asks for completions
        from .completion import complete

        complete()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    front = [a for a in argv[: _command_position(argv)]]
    if not argv or "-h" in front or "--help" in front:
        sys.stdout.write(_top_help())
        return exitcodes.OK if argv else exitcodes.BAD_INPUT
    if "--version" in front or "-V" in front:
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
    if name == "help":
        from .help import show

        return show(argv[position + 1:])
    if unknown_front:
        return _usage_error(f"unknown option {unknown_front[0]!r} before the command")
    parser, module = build_parser(name)
    rest = argv[position + 1:]
    try:
        args = parser.parse_intermixed_args(rest)      # inputs may stand between options
        if isinstance(getattr(args, "hierarchy", None), list) and not (args.hierarchy or args.from_list
                                                                         or args.glob):
            parser.error("HIERARCHY: give one or more files (or --from-list, --glob)")
    except UsageError as err:
        return _usage_error(str(err))
    args.debug = args.debug or debug
    from fkcore import diagnostics

    diagnostics.SHOW_LIBRARY_OUTPUT = args.debug      # libraries' own messages: only with --debug
    if isinstance(getattr(args, "hierarchy", None), list):
        from . import batch

        if batch.is_batch(args):
            return run_command(lambda a: batch.run(name, module, a), args)
        args.hierarchy = args.hierarchy[0]
    return run_command(module.run, args)


def _command_position(argv: list[str]) -> int:
    for i, arg in enumerate(argv):
        if not arg.startswith("-"):
            return i
    return len(argv)


def _usage_error(message: str) -> int:
    _error_line(f"fk: error: {message}")
    return exitcodes.BAD_INPUT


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
        return int(run(args) or exitcodes.OK)
    except InputError as err:
        _traceback_if(args.debug)
        # an error found computing on the hierarchy (an overflow) names no
        # file of its own: it is the hierarchy's
        hierarchy = getattr(args, "hierarchy", None)
        source = err.source or (hierarchy if isinstance(hierarchy, str) else None)
        where = f"{source}: " if source else ""
        _error_line(f"fk: error: {where}{err.message}")
        return exitcodes.BAD_INPUT
    except BrokenPipeError:
        # The reader went away (``fk pose ... | head``): not an error of ours,
        # but a comparison's verdict stands (fk diff A B | head -1)
        _silence_stdout()
        return getattr(args, "verdict", exitcodes.OK)
    except KeyboardInterrupt as err:       # Ctrl-C, or SIGTERM/SIGHUP (see entry)
        if _depth > 1:
            remove_pending()
            raise                          # a command run by another (batch, check): stop that one too
        return _interrupted(err)
    except Exception as err:  # noqa: BLE001 - the one place that reports bugs
        if signals.received is not None:   # a library's cleanup failed under a signal's exception
            if _depth > 1:
                remove_pending()
                raise Interrupted(signals.received) from None
            return _interrupted(Interrupted(signals.received))
        _traceback_if(args.debug)
        _error_line(f"fk: internal error: {type(err).__name__}: {err} "
                    "(run again with --debug for a traceback)")
        return exitcodes.INTERNAL
    finally:
        _depth -= 1


_depth = 0          # commands running in this process: batch and check run others inside


def _interrupted(err: KeyboardInterrupt) -> int:
    """Clean up after a signal; say so; the exit code 128+n."""
    number = signals.clean_up(err)
    _error_line(f"fk: interrupted ({signals.HANDLED.get(number, number)})")
    return 128 + number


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


def _silence_stdout() -> None:
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass


def entry() -> None:
    from fkcore.errors import InputError
    from fkcore.output import checked_stdout

    signals.install()
    checked_stdout()
    try:
        code = main()
    except SystemExit as done:                 # argparse's --help
        code = done.code if isinstance(done.code, int) else exitcodes.BAD_INPUT
    except KeyboardInterrupt as err:           # a signal before a command ran (or after)
        code = _interrupted(err)
    except Exception:                          # a library's cleanup failing under our signal's exception
        if signals.received is None:
            raise
        code = _interrupted(Interrupted(signals.received))
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
    except InputError as err:                 # stdout could not take what fk printed
        _error_line(f"fk: error: {err}")
        code = exitcodes.BAD_INPUT
    signals.cancel_retry()                     # no retry of a signal left to fire while Python shuts down
    sys.exit(code)


if __name__ == "__main__":
    # run as the package's main module, not as __main__: batch and check
    # import it, and the state here (the commands running) and in signals
    # must be one module's
    import importlib as _importlib

    _importlib.import_module(".main", __spec__.parent).entry()
