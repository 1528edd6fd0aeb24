"""Findings of the fourth bug hunt: each test failed before its fix."""

from __future__ import annotations

import numpy as np

from fkcore.raster import triangles as raster_triangles
from tests.hostile import assert_refused, run_in_process, run_subprocess


def _urdf_of_visuals(folder, visuals: list[str], name="robot.urdf"):
    """A one-link URDF carrying ``visuals`` (each a <visual> element)."""
    path = folder / name
    path.write_text('<robot name="r"><link name="base">' + "".join(visuals) + "</link></robot>")
    return path


# -- plot --mesh: the fill's bands are weighed -----------------------------------------------------------------------

def test_a_needle_spends_the_pixels_of_the_bands_it_makes_as_wide_as_the_canvas():
    """A needle from corner to corner has no area and a few hundred rows,
    but every band of pixel rows it reaches is as wide as its box: the box
    filter passes over the whole canvas for it (9 ms at 1024x768, 0.4 s at
    8192x8192), and that was not weighed."""
    size = (1024, 768)
    needle = np.array([[[0.0, 0.0], [1024.0, 768.0], [1024.0, 768.01]]])
    spent = []
    raster_triangles.triangle_cover(needle, np.ones((1, 3)), size, spend=spent.append)
    assert len(spent) == 1 and spent[0] >= 1024 * 768


def test_a_mesh_of_many_needles_is_refused_not_filled_for_minutes(tmp_path):
    """1,000 thin boxes seen diagonally (a 100 kB URDF) took 46 s at 4096x4096
    in two views, weighed as a few million pixels."""
    visual = ('<visual><origin rpy="0.785 0 0"/><geometry><box size="0.001 0.001 10"/></geometry></visual>')
    robot = _urdf_of_visuals(tmp_path, [visual] * 100)
    out = tmp_path / "needles.png"
    options = ["--mesh", "--view", "side", "--size", "400x400", "--max-pixels", "1000000"]
    line = assert_refused(run_in_process("plot", robot, *options, "-o", out), robot)
    assert "pixels filled by the mesh's triangles" in line and "--max-pixels" in line
    assert not out.exists()
    few = _urdf_of_visuals(tmp_path, [visual] * 2, "few.urdf")          # the same needles, a few: drawn
    assert run_in_process("plot", few, *options, "-o", out, "-q").code == 0 and out.stat().st_size > 0


# -- plot --mesh: each silhouette's set-up is weighed ----------------------------------------------------------------

def _small_boxes_robot(folder, parts: int, frames: int, name: str):
    """A URDF of ``parts`` small boxes on its base and a revolute joint, and
    ``frames`` frames of angles for it."""
    box = '<visual><origin xyz="0 0 {z}"/><geometry><box size="0.01 0.01 0.01"/></geometry></visual>'
    robot = folder / f"{name}.urdf"
    robot.write_text('<robot name="r"><link name="base">' + "".join(box.format(z=k / 100) for k in range(parts))
                     + '</link><link name="arm"/><joint name="j" type="revolute"><parent link="base"/>'
                     '<child link="arm"/><origin xyz="0 0 1"/><axis xyz="1 0 0"/>'
                     '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>')
    angles = folder / f"{name}.csv"
    angles.write_text("frame,j\n" + "".join(f"{f},{f % 10}\n" for f in range(frames)))
    return robot, angles


def test_many_small_parts_in_many_panels_are_refused_not_drawn_for_minutes(tmp_path):
    """Each part in each panel is a fill of its own, some 0.45 ms whatever
    it covers: 300 tiny boxes (a 28 kB URDF) on a contact sheet of 300
    frames took 41 s, weighed as 3 million pixels (1,000 by 1,000: 8
    minutes). The set-up of each is weighed now."""
    robot, angles = _small_boxes_robot(tmp_path, 30, 30, "many")
    out = tmp_path / "sheet.png"
    options = ["--mesh", "--grid", "--size", "400x300", "--max-pixels", "1000000"]
    line = assert_refused(run_in_process("plot", robot, "-a", angles, *options, "-o", out), robot)
    assert "pixels filled by the mesh's triangles" in line and "--max-pixels" in line
    assert not out.exists()
    robot, angles = _small_boxes_robot(tmp_path, 3, 3, "few")           # a few of them: drawn
    assert run_in_process("plot", robot, "-a", angles, *options, "-o", out, "-q").code == 0
    assert out.stat().st_size > 0


def test_a_fill_that_draws_nothing_still_spends_its_set_up():
    spent = []
    off_canvas = np.array([[[-50.0, -50.0], [-40.0, -50.0], [-50.0, -40.0]]])
    assert raster_triangles.triangle_cover(off_canvas, np.ones((1, 3)), (64, 64), spend=spent.append) is None
    assert spent == [raster_triangles.TRIANGLE_SETUP_WORK + raster_triangles.TRIANGLE_WORK]


# -- BVH: a Frame Time whose frames' times overflow ------------------------------------------------------------------

def test_a_bvh_frame_time_whose_last_frame_time_is_not_finite_is_refused(tmp_path):
    """Frame Time: 1e308 with 3 frames: the third frame's time is inf. fk
    printed numpy's overflow warnings and wrote a time of null, exit 0."""
    bvh = tmp_path / "huge_step.bvh"
    bvh.write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n"
                   "MOTION\nFrames: 3\nFrame Time: 1e308\n1\n2\n3\n")
    line = assert_refused(run_in_process("pose", bvh, "-o", tmp_path / "out.csv"), bvh, "line 13", "Frame Time")
    assert "not finite" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["huge_step.bvh"]
    # one frame at that step has a time of 0, and a large but finite last time is kept
    bvh.write_text(bvh.read_text().replace("Frames: 3", "Frames: 1").replace("2\n3\n", ""))
    assert run_in_process("pose", bvh, "-o", tmp_path / "out.csv").code == 0
    bvh.write_text(bvh.read_text().replace("Frames: 1", "Frames: 3").replace("1e308", "1e307") + "2\n3\n")
    done = run_in_process("pose", bvh, "-o", "-")
    assert done.code == 0 and done.stderr == b"" and b"2e+307" in done.stdout


# -- BVH: a long word that is no number ------------------------------------------------------------------------------

_ONE_JOINT = "HIERARCHY\nROOT a\n{{\nOFFSET {offset} 0 0\nCHANNELS 1 Xrotation\nEnd Site\n{{\nOFFSET 0 1 0\n}}\n}}\n" \
             "MOTION\nFrames: 1\nFrame Time: 0.1\n{row}\n"


def test_a_long_run_of_digits_that_is_no_number_is_refused_at_once(tmp_path):
    """The number pattern split a run of digits between ``\\d+`` and
    ``\\d*`` in every way before giving up: 30,000 digits and an x took
    15 s in an OFFSET and 53 s in a MOTION row (quadratic: 100 kB, ten
    minutes). The subprocess's timeout is only a guard."""
    word = "1" * 100_000 + "x"
    for where, text in (("line 4", _ONE_JOINT.format(offset=word, row="1")),
                        ("line 14", _ONE_JOINT.format(offset="0", row=word))):
        bvh = tmp_path / "digits.bvh"
        bvh.write_text(text)
        line = assert_refused(run_subprocess("pose", bvh, "-o", tmp_path / "out.csv", timeout=100), bvh, where)
        assert "not a number" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["digits.bvh"]
    bvh.write_text(_ONE_JOINT.format(offset="1" * 300, row="1." + "5" * 10_000 + "e-1"))      # long, but numbers
    done = run_in_process("pose", bvh, "-o", "-")
    assert done.code == 0, done.stderr


def test_an_angle_set_cell_of_a_long_run_of_digits_is_refused_at_once(tmp_path):
    """The same pattern read angle-set cells and --set values: a cell of
    20,000 digits and an x took 8 s to refuse (the csv module allows
    131,072 characters a cell: minutes a cell). The timeout is a guard."""
    from tests.conftest import SAMPLES

    angles = tmp_path / "digits.csv"
    angles.write_text("frame,link0,link1,link2,link3\n0," + "1" * 100_000 + "x,0,0,0\n")
    hierarchy = SAMPLES / "arm4" / "arm4.json"
    line = assert_refused(run_subprocess("pose", hierarchy, "-a", angles, "-o", tmp_path / "out.csv", timeout=100),
                          angles, "row 1, column 'link0'")
    assert "not a number" in line and len(line) < 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["digits.csv"]
    angles.write_text("frame,link0,link1,link2,link3\n0,1." + "5" * 100_000 + ",0,0,0\n")     # long, but a number
    assert run_in_process("pose", hierarchy, "-a", angles, "-o", tmp_path / "out.csv").code == 0


# -- limits: a value outside limits too large to show in degrees ------------------------------------------------------

def test_a_value_outside_limits_of_1e307_radians_is_one_line(tmp_path):
    """The message showed the limits in degrees through numpy scalars: a
    URDF limit of 1e307 rad overflowed, and numpy's warning (two more lines)
    went to stderr before the error."""
    robot = tmp_path / "far.urdf"
    robot.write_text('<robot name="r"><link name="a"/><link name="b"/><joint name="j1" type="revolute">'
                     '<parent link="a"/><child link="b"/><limit lower="1e307" upper="1e308"/></joint></robot>')
    line = assert_refused(run_in_process("pose", robot, "--set", "j1=1e300", "-o", tmp_path / "out.csv"),
                          "--set", "joint 'j1'", "outside its limits")     # (the URDF joint the user named)
    assert "[inf, inf]" in line


def test_a_bvh_frame_time_too_short_for_a_frame_rate_is_refused_as_the_files(tmp_path):
    """Frame Time: 1e-320 (a denormal): its rate is inf, and fk convert
    blamed an --fps the user never gave ("--fps: must be a positive number,
    got inf")."""
    bvh = tmp_path / "tiny_step.bvh"
    bvh.write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n"
                   "MOTION\nFrames: 3\nFrame Time: 1e-320\n1\n2\n3\n")
    line = assert_refused(run_in_process("convert", bvh, "-o", tmp_path / "out.bvh"), bvh, "line 13", "Frame Time")
    assert "--fps" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny_step.bvh"]


def test_a_bvh_word_or_name_of_a_huge_line_is_cut_in_the_message(tmp_path):
    """A word and a joint name may be a whole line of the file: the
    messages quoted them whole (a 200 kB name made a 200 kB line on stderr)."""
    name, word = "N" * 200_000, "1" * 100_000 + "x"
    bvh = tmp_path / "long.bvh"
    for text in (f"HIERARCHY\nROOT {name}\n{{\nOFFSET 0 0 0\nCHANNELS 7 Xrotation\n}}\nMOTION\n",
                 f"HIERARCHY\nROOT {name}\n{{\nOFFSET 0 0 0\nJOINT {name}\n{{\nOFFSET 0 0 0\n}}\n}}\nMOTION\n",
                 _ONE_JOINT.format(offset=word, row="1"),
                 f"HIERARCHY\nROOT a\n{{\nOFFSET 0 0 0\n{word}\n}}\nMOTION\n"):
        bvh.write_text(text)
        line = assert_refused(run_in_process("info", bvh), bvh)
        assert len(line) < 400, line[:400]


# -- plot: colouring chains ------------------------------------------------------------------------------------------

def test_chain_colours_of_a_joint_with_thousands_of_children_take_one_pass(tmp_path):
    """Each child asked for the subtree sizes of all its siblings: a BVH
    root with 20,000 children (600 kB) took five minutes in fk plot, and a
    comb (a chain with a leaf at each joint) was quadratic too. The
    subprocess's timeout is only a guard."""
    import subprocess
    import sys

    from tests.conftest import ROOT

    script = """
import types, numpy as np
from fkcore.plot.marks import chain_colors, GREY
def skeleton(parents):
    children = [[] for _ in parents]
    for j, p in enumerate(parents):
        if p >= 0:
            children[p].append(j)
    return types.SimpleNamespace(n_joints=len(parents), parents=np.array(parents), children=children,
                                 names=[f"j{j}" for j in range(len(parents))])
n = 30_000
star = chain_colors(skeleton([-1] + [0] * n))
assert star[0] == GREY and star[1] == GREY and len(set(star[2:])) == 5      # the first child is the trunk
comb = chain_colors(skeleton([-1] + [j - 1 if j % 2 else j - 2 for j in range(1, 2 * n)]))
assert comb[0] == GREY and comb[-2] == GREY
print("ok")
"""
    done = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, timeout=120)
    assert done.returncode == 0 and done.stdout == b"ok\n", done.stderr.decode()[-2000:]


# -- plot --mesh: each triangle's own passes are weighed -------------------------------------------------------------

def _specks(folder, n: int, frames: int, name: str):
    """A JSON hierarchy whose joint carries an OBJ of ``n`` specks (triangles
    of a thousandth of the figure, spread over it), and ``frames`` frames."""
    import json

    rng = np.random.default_rng(4)
    corners = rng.uniform(-1, 1, (n, 1, 3)) + np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0]])
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in corners.reshape(-1, 3)]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(n)]
    (folder / f"{name}.obj").write_text("\n".join(lines) + "\n")
    hierarchy = folder / f"{name}.json"
    hierarchy.write_text(json.dumps({"joints": [{"name": "root", "rotate": "y",
                                                 "geometry": {"shape": "mesh", "file": f"{name}.obj"}}]}))
    angles = folder / f"{name}.csv"
    angles.write_text("frame,root\n" + "".join(f"{f},{f}\n" for f in range(frames)))
    return hierarchy, angles


def test_a_contact_sheet_of_a_mesh_of_many_specks_is_refused_not_drawn_for_minutes(tmp_path):
    """Each triangle costs its passes (some 2.8 us) whatever it covers: 1,000
    frames of a mesh of 100,000 specks would take 45 minutes, weighed as
    0.4 pixels a speck and frame."""
    hierarchy, angles = _specks(tmp_path, 20_000, 20, "specks")
    out = tmp_path / "sheet.png"
    options = ["--mesh", "--grid", "--size", "400x300", "--max-pixels", "1000000"]
    line = assert_refused(run_in_process("plot", hierarchy, "-a", angles, *options, "-o", out), hierarchy)
    assert "pixels filled by the mesh's triangles" in line
    assert not out.exists()
    hierarchy, angles = _specks(tmp_path, 200, 4, "few")                # a few specks: drawn
    assert run_in_process("plot", hierarchy, "-a", angles, *options, "-o", out, "-q").code == 0
    assert out.stat().st_size > 0


# -- reported by the hunt, fixed where it lay (skeleton.py, sampling.py) --------------------------------------------

def test_a_mimic_multiplier_that_overflows_is_one_line(tmp_path):
    """A mimic of multiplier 1e308 on a leader at 150 degrees: numpy's
    overflow warning (two lines) came before forward's error."""
    robot = tmp_path / "mimic.urdf"
    robot.write_text('<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
                     '<joint name="j1" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>'
                     '<joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/>'
                     '<limit lower="-1e308" upper="1e308" effort="1" velocity="1"/>'
                     '<mimic joint="j1" multiplier="1e308"/></joint></robot>')
    line = assert_refused(run_in_process("pose", robot, "--set", "j1=150", "-o", tmp_path / "out.csv"), robot)
    assert "not finite" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mimic.urdf"]


def test_a_frame_count_of_hundreds_of_digits_is_shown_as_a_power_of_ten(tmp_path):
    """Frame Time 1e307 s at --fps 1: the count of frames asked for was
    printed whole, about 300 digits in the line."""
    bvh = tmp_path / "slow.bvh"
    bvh.write_text("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 1 Xrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n"
                   "MOTION\nFrames: 3\nFrame Time: 1e307\n1\n2\n3\n")
    line = assert_refused(run_in_process("pose", bvh, "--fps", "1", "-o", tmp_path / "out.csv"), "--fps", "--max-frames")
    assert "2e+307 frames" in line and len(line) < 300
