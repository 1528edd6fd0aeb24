"""The man page, generated from fk's own parsers (argparse-manpage):

  python -m fk_cli.manpage > docs/fk.1      # then: man ./docs/fk.1

tests/test_cli_habits.py checks that docs/fk.1 is what this prints now.
"""

from __future__ import annotations

# the page's date stays put so the generated page is reproducible
PAGE_DATE = "2026-12-15"


def manpage() -> str:
    from argparse_manpage.manpage import Manpage

    from fkcore import __version__

    from . import exitcodes
    from .commands import full_parser

    parser = full_parser()
    parser.epilog = "exit codes: " + "; ".join(f"{code} {text}" for code, text in exitcodes.DESCRIPTIONS)
    page = Manpage(parser, _data={"date": PAGE_DATE, "project_name": "fk", "version": __version__,
                                  "manual_title": "fk manual", "manual_section": "1"})
    return str(page)


if __name__ == "__main__":
    import sys

    sys.stdout.write(manpage())
