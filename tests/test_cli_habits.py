"""The command line as scripts and shells use it: no abbreviations, one-line
errors with a did-you-mean, fk help, -V, completion, the man page."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT, SAMPLES, run_fk

ARM = SAMPLES / "arm4" / "arm4.json"


@pytest.mark.parametrize("option, suggestion", [("--column", "--columns"), ("--colums=parent", "--columns"),
                                                ("--jbos", "--jobs"), ("--frmae", "--frame")])
def test_an_unknown_or_abbreviated_option_is_one_line_with_a_suggestion(option, suggestion):
    result = run_fk("pose", ARM, option, "parent")
    assert result.returncode == 2 and result.stdout == b""
    lines = result.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fk: error: {option.split('=')[0]}: unknown option")
    assert f"did you mean '{suggestion}'?" in lines[0]


def test_bad_option_values_are_one_line_naming_the_option():
    lines = run_fk("pose", ARM, "--jobs", "many").stderr.decode().splitlines()
    assert lines == ["fk: error: --jobs: invalid int value: 'many'; 'fk pose --help' lists the options"]
    lines = run_fk("pose").stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fk: error: HIERARCHY: give one or more files")


def test_help_and_version_spellings():
    assert run_fk("help", "pose").stdout == run_fk("pose", "--help").stdout
    assert run_fk("help").stdout == run_fk("--help").stdout
    for spelling in ("--help", "-h"):        # the help command's own help, as every command has
        own = run_fk("help", spelling)
        assert own.returncode == 0 and own.stdout == run_fk("help", "help").stdout
        assert own.stdout.startswith(b"usage: fk help")
    assert run_fk("-V").stdout == run_fk("--version").stdout
    wrong = run_fk("help", "posee")
    assert wrong.returncode == 2 and "did you mean 'pose'?" in wrong.stderr.decode()


@pytest.mark.parametrize("shell", ["bash", "zsh", "fish"])
def test_completion_scripts_for_each_shell(shell):
    script = run_fk("completion", shell)
    assert script.returncode == 0 and b"fk" in script.stdout and len(script.stdout) > 200


@pytest.mark.parametrize("line, expected", [("fk pose --col", "--columns"), ("fk con", "convert"),
                                            ("fk plot --vi", "--view")])
def test_the_shell_is_answered_from_the_parsers(line, expected):
    """What argcomplete's shell code asks fk when TAB is pressed."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "_ARGCOMPLETE": "1", "_ARGCOMPLETE_IFS": "\n",
           "COMP_LINE": line, "COMP_POINT": str(len(line))}
    # argcomplete answers on descriptor 8 and talks on 9, as its shell code sets them up
    proc = subprocess.run(["bash", "-c", f"{sys.executable} -m fk_cli.main 8>&1 9>&2"], env=env, cwd=ROOT,
                          capture_output=True, timeout=60)
    assert proc.returncode == 0, proc.stderr.decode()
    assert expected in [word.strip() for word in proc.stdout.decode().split("\n")]


def test_the_man_page_is_generated_from_the_parsers():
    from fk_cli.manpage import manpage

    committed = (ROOT / "docs" / "fk.1").read_text()
    assert committed == manpage(), "docs/fk.1 is stale: python -m fk_cli.manpage > docs/fk.1"
    for command in ("fk pose", "fk convert", "--max-frames", "128+n"):
        assert command.replace("-", "\\-") in committed
