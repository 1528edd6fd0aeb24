"""``python -m fkcore``: the fk command (a launcher only: the library itself
never imports the command line)."""

from fk_cli.main import entry

entry()
