"""``fk``: forward kinematics for joint hierarchies, on a matrix stack.

The entry point: the top-level options, then the chosen subcommand
(``commands``: the table and parsers), run as one command or as a batch,
through ``running.run_command``, which turns errors into exit codes.
"""

from __future__ import annotations

import sys

from fkcore.errors import Interrupted

from . import exitcodes, running, signals
from .commands import COMMANDS, UsageError, build_parser


def _version() -> str:
    from fkcore import __version__

    return __version__


def _top_help() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = [
        "usage: fk [-V] [--debug] <command> [options] HIERARCHY ...",
        "",
        "Forward kinematics on a matrix stack: joint hierarchies (JSON, glTF 2.0,",
        "USD, BVH, URDF) and angle sets in; joint tables, posed meshes, plots and",
        "converted files out.",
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


def main(argv: list[str] | None = None) -> int:
    if argv is None and "_ARGCOMPLETE" in __import__("os").environ:      # the shell asks for completions
        from .completion import complete

        complete()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    front = argv[: _command_position(argv)]
    if not argv or "-h" in front or "--help" in front:
        sys.stdout.write(_top_help())
        if argv:
            return exitcodes.OK
        # bare `fk`: the help for the reader, and the usage error's one line for a script's log
        return _usage_error(f"no command given (choose from {', '.join(COMMANDS)})")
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
            return running.run_command(lambda a: batch.run(name, module, a), args)
        args.hierarchy = args.hierarchy[0]
    return running.run_command(module.run, args)


def _command_position(argv: list[str]) -> int:
    for i, arg in enumerate(argv):
        if not arg.startswith("-"):
            return i
    return len(argv)


def _usage_error(message: str) -> int:
    running.error_line(f"fk: error: {message}")
    return exitcodes.BAD_INPUT


def entry() -> None:
    import os

    # Before numpy is imported (it reads this once): no huge pages asked for
    # large arrays unless the user asks. numpy madvises them, and where the
    # kernel compacts memory for such a fault (transparent_hugepage/defrag
    # "madvise", the usual default) a fragmented machine stalls in the
    # kernel: fk's skinning of a stage took 1.2 s, 1.6 s of it system time,
    # in 3 runs of 4 instead of 0.35 s (numpy issue 31590). Huge pages saved
    # ~15 % when the kernel had them free; a pipeline gets the same time on
    # every run instead.
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
    from fkcore.errors import InputError
    from fkcore.output import checked_stdout

    signals.install()
    checked_stdout()
    try:
        code = main()
    except SystemExit as done:                 # argparse's --help
        code = done.code if isinstance(done.code, int) else exitcodes.BAD_INPUT
    except KeyboardInterrupt as err:           # a signal before a command ran (or after)
        code = running.interrupted(err)
    except Exception:                          # a library's cleanup failing under our signal's exception
        if signals.received is None:
            raise
        code = running.interrupted(Interrupted(signals.received))
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        running.silence_stdout()
    except InputError as err:                 # stdout could not take what fk printed
        running.error_line(f"fk: error: {err}")
        code = exitcodes.BAD_INPUT
    signals.cancel_retry()                     # no retry of a signal left to fire while Python shuts down
    sys.exit(code)


if __name__ == "__main__":
    # run as the package's main module, not as __main__: batch and check
    # import it, and the state here (the commands running) and in signals
    # must be one module's
    import importlib as _importlib

    _importlib.import_module(".main", __spec__.parent).entry()
