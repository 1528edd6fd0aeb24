"""What C++ libraries write to descriptor 2 while fk reads is kept off
stderr, in a memfd where the system has one, else a temporary file."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from fkcore import diagnostics
from tests.conftest import ROOT, SAMPLES


def _write_to_descriptor_2(text: bytes) -> str:
    with diagnostics.library_output():
        os.write(2, text)
        with diagnostics.library_output():          # nested blocks share the outer one
            os.write(2, b" and more")
    return diagnostics.captured()


@pytest.mark.parametrize("memfd", [True, False], ids=["memfd", "temporary-file"])
def test_descriptor_2_is_captured_and_given_back(monkeypatch, capfd, memfd):
    if not memfd:
        def refused(*_args, **_kwargs):
            raise OSError(38, "Function not implemented")
        monkeypatch.setattr(os, "memfd_create", refused, raising=False)
    capfd.readouterr()
    assert _write_to_descriptor_2("Warning: in stage.cpp é".encode()) == "Warning: in stage.cpp é and more"
    os.write(2, b"after")                       # descriptor 2 is stderr again
    assert capfd.readouterr().err == "after"


def test_reading_a_stage_imports_no_tempfile():
    """tempfile (with shutil, random, bz2 and lzma) was 4-10 ms of start-up."""
    stage = SAMPLES / "usd" / "openusd" / "testUsdviewSkinning" / "arm.usda"
    code = ("import sys\nfrom fk_cli.main import main\n"
            f"main(['pose', {str(stage)!r}, '-q'])\n"
            "print(sorted({'tempfile', 'shutil', 'random'} & set(sys.modules)), file=sys.stderr)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, cwd=ROOT)
    assert out.stderr.decode().strip().splitlines()[-1] == "[]", out.stderr
