"""The README's examples, run as written (issue 13, item 10).

Every line of the README's ```sh blocks is a command a newcomer may paste at
the repository root. Each one runs here in its own temporary folder that
holds ``samples`` (a link to a private copy of samples/, checked unchanged
afterwards) and ``.venv`` (a link to the venv running the tests, whose bin
also comes first on PATH), so outputs such as ``-o out/man.glb`` land in the
temporary folder, never in the repository. Variable assignments (``M=...``)
and ``. .venv/bin/activate`` apply to the lines after them, as in a shell.
The set-up commands (venv creation and pip install) are what CI runs: they
are recognised and not run, but the fk command the first one ends with is,
and its message on stderr is the one the README quotes. Output shown in the
README (the ``fk info`` tree) must be what fk prints; the JSON hierarchy,
the fk check manifest and the Python example run too.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
VENV_BIN = Path(sys.executable).parent        # the venv running the tests (.venv/bin)
SETUP_PREFIX = "python3 -m venv .venv && "
OPTIONAL_TOOLS = ("jq",)                      # tools an example uses that the project does not install


@dataclass(frozen=True)
class Block:
    lang: str
    start: int          # line number (1-based) of the first line inside the fence
    lines: tuple[str, ...]


def readme_blocks() -> list[Block]:
    blocks, lang, start, body = [], None, 0, []
    for number, line in enumerate(README.read_text(encoding="utf-8").splitlines(), 1):
        fence = re.match(r"^```(\S*)\s*$", line)
        if fence and lang is None:
            lang, start, body = fence.group(1), number + 1, []
        elif line.rstrip() == "```" and lang is not None:
            blocks.append(Block(lang, start, tuple(body)))
            lang = None
        elif lang is not None:
            body.append(line)
    assert lang is None, "README.md: a code block is not closed"
    return blocks


@dataclass(frozen=True)
class Example:
    line: int           # README line number
    command: str
    prelude: tuple[str, ...]   # assignments and activation seen before it in its block and earlier ones


ASSIGNMENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*=")
ACTIVATION = re.compile(r"^(\.|source)\s+\S*activate\b")


def shell_lines(block: Block):
    """(line number, text) of each command line: blanks and comments skipped, ``\\`` joined."""
    pending, first = "", 0
    for offset, raw in enumerate(block.lines):
        line = raw.strip()
        if not pending and (not line or line.startswith("#")):
            continue
        if not pending:
            first = block.start + offset
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        yield first, pending + line
        pending = ""
    assert not pending, f"README.md:{first}: a continued line never ends"


def readme_examples() -> tuple[list[Example], list[tuple[int, str]]]:
    examples, setup, prelude = [], [], []
    for block in readme_blocks():
        if block.lang != "sh":
            continue
        for number, line in shell_lines(block):
            if line.startswith(SETUP_PREFIX):
                setup.append((number, line))
            elif ASSIGNMENT.match(line) or ACTIVATION.match(line):
                prelude.append(line)
            else:
                examples.append(Example(number, line, tuple(prelude)))
    return examples, setup


EXAMPLES, SETUP = readme_examples()


def example_id(example: Example) -> str:
    words = re.sub(r"\s+#.*$", "", example.command)
    return f"L{example.line}:{words[:60]}"


# --- where the examples run -------------------------------------------------------

def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def samples_copy(tmp_path_factory):
    copy = tmp_path_factory.mktemp("readme_samples") / "samples"
    shutil.copytree(ROOT / "samples", copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy, snapshot(copy)


@pytest.fixture
def workdir(tmp_path, samples_copy):
    """A fresh folder that looks like the repository root to the examples."""
    copy, before = samples_copy
    (tmp_path / "samples").symlink_to(copy, target_is_directory=True)
    (tmp_path / ".venv").symlink_to(VENV_BIN.parent, target_is_directory=True)
    yield tmp_path
    assert snapshot(copy) == before, "an example changed files under samples/"


def shell_env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONWARNINGS", None)
    env["PATH"] = str(VENV_BIN) + os.pathsep + env.get("PATH", "")
    return env


def run_shell(script: str, cwd: Path) -> subprocess.CompletedProcess:
    """Run lines as bash does, stopping at the first failure; a pipeline fails when any stage does."""
    return subprocess.run(["bash", "--noprofile", "--norc", "-c", "set -eo pipefail\n" + script],
                          cwd=cwd, env=shell_env(), capture_output=True, timeout=120)


def report(result: subprocess.CompletedProcess) -> str:
    return (f"exit {result.returncode}\n--- stderr ---\n{result.stderr.decode(errors='replace')[-3000:]}"
            f"\n--- stdout ---\n{result.stdout.decode(errors='replace')[-1500:]}")


def test_fk_is_in_the_venv():
    assert (VENV_BIN / "fk").exists(), f"{VENV_BIN / 'fk'} is missing: run the README's set-up"


def test_the_readme_has_its_examples():
    assert len(EXAMPLES) >= 20, [e.command for e in EXAMPLES]
    assert any(ACTIVATION.match(p) for p in EXAMPLES[-1].prelude), "the examples never activate the venv"


def test_a_broken_example_fails_here(workdir):
    """The runner sees a failure anywhere in a pipeline (what a broken example looks like)."""
    result = run_shell("fk pose samples/missing.json | head", workdir)
    assert result.returncode != 0
    assert b"fk: error" in result.stderr


@pytest.mark.parametrize("example", EXAMPLES, ids=example_id)
def test_example_runs(example, workdir):
    for tool in OPTIONAL_TOOLS:
        if re.search(rf"(^|\|)\s*{tool}\b", example.command) and shutil.which(tool) is None:
            pytest.skip(f"{tool} is not installed")
    result = run_shell("\n".join([*example.prelude, example.command]), workdir)
    assert result.returncode == 0, f"README.md:{example.line}: {example.command}\n{report(result)}"
    assert b"Traceback" not in result.stderr, report(result)


# --- the set-up ---------------------------------------------------------------

def test_setup_commands_are_recognised_and_the_test_command_is_what_ci_runs():
    assert len(SETUP) == 2, SETUP
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert SETUP[1][1] in ci, "the README's test command is not the line .ci/run runs"


def test_setup_ends_with_the_fk_command_and_message_the_readme_quotes(workdir):
    line = SETUP[0][1]
    parts = line.split(" && ")
    assert parts[0] == "python3 -m venv .venv" and parts[1].startswith(".venv/bin/pip install ")
    fk_parts = [p for p in parts[2:] if p.startswith(".venv/bin/fk ")]
    assert fk_parts == parts[2:], parts
    result = run_shell("\n".join(fk_parts), workdir)
    assert result.returncode == 0, report(result)
    quoted = re.search(r"The first prints `([^`]+)` on\s+stderr", README.read_text(encoding="utf-8"))
    assert quoted, "README.md no longer says what the set-up prints"
    assert result.stderr.decode().strip() == quoted.group(1)


# --- output shown in the README, and the other runnable blocks ----------------------

INFO_BLOCKS = [b for b in readme_blocks() if b.lang == "" and b.lines
               and re.match(r"^samples/\S+: ", b.lines[0])]


def test_the_readme_shows_fk_info_output():
    assert INFO_BLOCKS


@pytest.mark.parametrize("block", INFO_BLOCKS, ids=lambda b: f"L{b.start}")
def test_shown_fk_info_output_is_what_fk_prints(block, workdir):
    path = block.lines[0].split(": ", 1)[0]
    result = run_shell(f"fk info {path}", workdir)
    assert result.returncode == 0, report(result)
    assert result.stdout.decode().splitlines() == list(block.lines)


def test_the_json_hierarchy_example_is_a_valid_hierarchy(workdir):
    hierarchies = [b for b in readme_blocks() if b.lang == "json" and '"fk-hierarchy"' in "\n".join(b.lines)]
    assert hierarchies
    for number, block in enumerate(hierarchies):
        name = f"example{number}.json"
        (workdir / name).write_text("\n".join(block.lines) + "\n", encoding="utf-8")
        json.loads((workdir / name).read_text(encoding="utf-8"))
        result = run_shell(f"fk info {name}", workdir)
        assert result.returncode == 0, f"README.md:{block.start}\n{report(result)}"


def test_the_check_manifest_example_passes(workdir):
    manifests = [b for b in readme_blocks() if b.lang == "toml"]
    assert manifests
    for number, block in enumerate(manifests):
        suite = workdir / f"suite{number}"     # paths are relative to the manifest, kept inside its folder
        shutil.copytree(workdir / "samples", suite)
        (suite / "readme.toml").write_text("\n".join(block.lines) + "\n", encoding="utf-8")
        result = run_shell(f"fk check {suite.name}/readme.toml", workdir)
        assert result.returncode == 0, f"README.md:{block.start}\n{report(result)}"


def test_the_library_example_runs(workdir):
    blocks = [b for b in readme_blocks() if b.lang == "python"]
    assert blocks
    for block in blocks:
        result = subprocess.run([sys.executable, "-c", "\n".join(block.lines)], cwd=workdir,
                                env=shell_env(), capture_output=True, timeout=120)
        assert result.returncode == 0, f"README.md:{block.start}\n{report(result)}"
