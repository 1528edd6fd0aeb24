"""Show the help of fk, or of one command: fk help [COMMAND]."""

from __future__ import annotations

TAKES_LIMITS = False


def add_arguments(parser) -> None:
    parser.add_argument("topic", metavar="COMMAND", nargs="?", help="the command to explain (default: fk itself)")


def show(words: list[str]) -> int:
    """What ``fk help WORDS`` prints; the exit code."""
    import sys

    from . import exitcodes, main

    words = [w for w in words if w != "--debug"]
    if words in (["-h"], ["--help"]):               # fk help --help: the help command's own
        words = ["help"]
    if not words:
        sys.stdout.write(main._top_help())
        return exitcodes.OK
    if words[0] not in main.COMMANDS or len(words) > 1:
        from fkcore.skeleton import did_you_mean

        return main._usage_error(f"help: no command {words[0]!r}{did_you_mean(words[0], main.COMMANDS)} "
                                 f"(choose from {', '.join(main.COMMANDS)})")
    parser, _ = main.build_parser(words[0])
    sys.stdout.write(parser.format_help())
    return exitcodes.OK


def run(args) -> int:
    return show([args.topic] if args.topic else [])
