"""The command table and its parsers: each subcommand's module, imported
only when chosen (``fk --help`` and ``fk pose x.json`` load nothing they do
not use), its options, and argparse set up the way fk reports usage errors."""

from __future__ import annotations

import argparse
import importlib

# name -> (module, relative to the cli package, one-line summary)
COMMANDS: dict[str, tuple[str, str]] = {
    "pose": (".pose", "compute joint positions for angle sets: write the joint coordinate table"),
    "mesh": (".mesh", "write the posed mesh: skinned and rigid meshes moved by their joints"),
    "plot": (".plot", "draw skeletons to PNG or animated GIF: views, onion skins, contact sheets, joint traces"),
    "convert": (".convert", "convert hierarchies and their animation between JSON, glTF, USD and BVH"),
    "diff": (".diff", "compare two joint tables, meshes or images within tolerances (exit 1 when they differ)"),
    "check": (".check", "run a regression suite from a manifest: commands, expected files, tolerances"),
    "info": (".info", "describe a hierarchy: the joint tree, channels, roots and end effectors"),
    "help": (".help", "show the help of fk or of one command (fk help pose)"),
    "completion": (".completion", "print shell completion for bash, zsh or fish (eval \"$(fk completion bash)\")"),
}


class UsageError(Exception):
    """A command line argparse could not take: one error line, exit 2."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """argparse's formatter, sized as argparse sizes it but without shutil:
    argparse makes a formatter at every add_argument (to check a metavar),
    and its first one imports shutil, and bz2, lzma and zlib with it, for
    the terminal's width: a tenth of what fk adds to numpy's start-up."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None, **later):
        if width is None:
            width = terminal_columns() - 2
        # (``later``: what newer argparse versions pass, such as colour)
        super().__init__(prog, indent_increment, max_help_position, width, **later)


def terminal_columns(fallback: int = 80) -> int:
    """``shutil.get_terminal_size().columns``: $COLUMNS, else the width of
    the terminal on standard output, else ``fallback``."""
    import os
    import sys

    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns or fallback
        except (AttributeError, ValueError, OSError):
            columns = fallback
    return columns


class Parser(argparse.ArgumentParser):
    """argparse as scripts want it: no abbreviated options (``--column``
    must not quietly mean ``--columns``), and errors as one line with a
    did-you-mean instead of the usage block."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        kwargs.setdefault("formatter_class", HelpFormatter)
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
            owners = _commands_with_option(name, parser.prog.split()[-1])
            if owners:
                return f"{name}: an option of {' and '.join('fk ' + o for o in owners)}, not of {parser.prog}"
            return f"{name}: unknown option{did_you_mean(name, known)}"
        return f"{words[0]}: unexpected argument"
    if message.startswith("argument "):
        head, _, rest = message[len("argument "):].partition(": ")
        return f"{head.split('/')[-1]}: {rest}"
    return message


def _commands_with_option(option: str, this: str) -> list[str]:
    """The other subcommands that take ``option`` (``--onion`` given to fk
    pose belongs to fk plot): their parsers are built only on this error's path."""
    owners = []
    for name in COMMANDS:
        if name != this:
            other, _ = build_parser(name)
            if any(option in action.option_strings for action in other._actions):
                owners.append(name)
    return owners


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
                                           "USD, BVH, URDF) and angle sets in; joint tables, posed meshes, plots and "
                                           "converted files out")
    parser.add_argument("-V", "--version", action="store_true", help="print the version")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, summary) in COMMANDS.items():
        module = importlib.import_module(module_name, __package__)
        configure(commands.add_parser(name, help=summary, description=module.__doc__,
                                      formatter_class=HelpFormatter), module)
    return parser


def add_limits(parser: argparse.ArgumentParser) -> None:
    from fkcore.limits import LIMITS, OPTIONS

    group = parser.add_argument_group("limits (what one input may ask of fk; raise them for big jobs)")
    helps = {"input_mib": "MiB of one input file or stream read whole", "frames": "frames posed or drawn at once",
             "elements": "vertices, points or array elements in one mesh or accessor",
             "pixels": "pixels one plot draws (every frame of a GIF; a --mesh may fill 4 times as many, "
                       "its strokes test twice as many)"}
    for field, option in OPTIONS.items():
        group.add_argument(option, type=int, metavar="N", dest=f"limit_{field}",
                           help=f"{helps[field]} (default {getattr(LIMITS, field):,})")
