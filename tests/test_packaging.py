"""What the distribution installs: its own names, no top-level 'cli'."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile

from tests.conftest import ROOT


def test_the_wheel_installs_fk_cli_and_fkcore_and_no_cli(tmp_path):
    # built from a copy of the tracked files: setuptools writes build/ into the tree it builds
    source = tmp_path / "source"
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for name in filter(None, tracked.decode().split("\0")):
        if name.startswith(("fkcore/", "cli/")) or name in ("pyproject.toml", "README.md"):
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, source / name)
    def installed(folder):
        parts = folder.relative_to(source).parts
        return "/".join(("fk_cli",) + parts[1:] if parts[0] == "cli" else parts)

    packages = {installed(p.parent) for p in source.rglob("__init__.py")}
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                    "-w", str(tmp_path), str(source)], check=True, capture_output=True, timeout=300)
    (wheel,) = tmp_path.glob("fkstack-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {name.split("/")[0] for name in names}
    assert {"fk_cli", "fkcore"} <= tops
    assert "cli" not in tops
    # every package of the tree is in the wheel (a subpackage left out of
    # pyproject's list would install a fk that fails on its first import)
    assert packages <= {n.rsplit("/", 1)[0] for n in names if n.endswith("/__init__.py")}, packages
    entry_points = next(n for n in zipfile.ZipFile(wheel).namelist() if n.endswith("entry_points.txt"))
    assert "fk = fk_cli.main:entry" in zipfile.ZipFile(wheel).read(entry_points).decode()


def test_python_m_fkcore_runs_the_command(tmp_path):
    out = subprocess.run([sys.executable, "-m", "fkcore", "-V"], capture_output=True, cwd=tmp_path, timeout=60)
    assert out.returncode == 0 and out.stdout.decode().startswith("fk ")
