"""fk the command asks numpy for no huge pages unless the user does: on a
machine whose memory is fragmented, each huge-page fault numpy's madvise
asks for stalls while the kernel compacts memory (skinning a stage took
1.2 s instead of 0.35 s, most of it system time, in 3 runs of 4)."""

import subprocess
import sys

import pytest

from tests.conftest import ROOT, SAMPLES

# fk's own entry point, then what numpy was told when fk imported it
_CHILD = """
import sys
from fk_cli import main
sys.argv = ["fk", "pose", sys.argv[1], "-o", sys.argv[2], "-q"]
try:
    main.entry()
except SystemExit as done:
    assert done.code == 0, done.code
from numpy._core import multiarray
print(multiarray._get_madvise_hugepage())
"""


@pytest.mark.parametrize("users_setting, expected", [(None, "False"), ("1", "True"), ("0", "False")])
def test_huge_pages_are_off_unless_the_user_turns_them_on(tmp_path, users_setting, expected):
    from tests.in_process import child_environment

    env = child_environment({"PYTHONPATH": str(ROOT)})
    env.pop("NUMPY_MADVISE_HUGEPAGE", None)
    if users_setting is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = users_setting
    r = subprocess.run([sys.executable, "-c", _CHILD, str(SAMPLES / "arm4" / "arm4.json"), str(tmp_path / "a.csv")],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == expected
    assert (tmp_path / "a.csv").stat().st_size > 0
