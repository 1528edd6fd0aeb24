"""The README's performance table, from one run of bench/bench.py: each
bench function adds its rows (fk's figure beside its peer's, from the same
rounds), and ``--readme`` writes them between the table's markers."""

from __future__ import annotations

import re
from pathlib import Path

ROWS: list[tuple[str, str, str, str, str]] = []
BEGIN, END = "<!-- bench table: begin -->", "<!-- bench table: end -->"


def add(measure: str, fk: str, peer: str, versus: str, target: str = "") -> None:
    """One row: what is measured, fk's figure, the peer and its figure, fk
    against the peer (``timing.speedup``), and the goal it is held to."""
    ROWS.append((measure, fk, peer, versus, target))


def table(header: str) -> str:
    lines = [header, "",
             "| measure | fk | peer, same run | fk against the peer | goal |",
             "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in ROWS]
    return "\n".join(lines)


def write_readme(path: Path, header: str) -> None:
    text = path.read_text("utf-8")
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no {BEGIN} ... {END} markers")
    path.write_text(pattern.sub(lambda _: f"{BEGIN}\n{table(header)}\n{END}", text), "utf-8")
