"""Print shell completion for fk, generated from its parsers by argcomplete.

  eval "$(fk completion bash)"          # in ~/.bashrc
  eval "$(fk completion zsh)"           # in ~/.zshrc
  fk completion fish | source           # in ~/.config/fish/config.fish
"""

from __future__ import annotations

TAKES_LIMITS = False
SHELLS = ("bash", "zsh", "fish")


def add_arguments(parser) -> None:
    parser.add_argument("shell", choices=SHELLS, help="the shell to complete in")


def run(args) -> int:
    import sys

    import argcomplete

    sys.stdout.write(argcomplete.shellcode(["fk"], shell=args.shell))
    return 0


def complete() -> None:
    """Answer the shell's completion request (argcomplete exits when done)."""
    import argcomplete

    from .commands import full_parser

    argcomplete.autocomplete(full_parser())
