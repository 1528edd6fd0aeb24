"""A plot's strokes and labels are weighed before they are drawn: a small
hostile file (a contact sheet of a thousand frames of a thousand long bones,
or of a thousand labelled joints) is refused in one line under --max-pixels
or --max-elements, not drawn for minutes; what a plot of a real file draws
stays well inside both."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fkcore import limits
from fkcore.errors import InputError
from fkcore.plot import labels
from fkcore.raster import Canvas
from fkcore.raster import strokes as raster_strokes
from tests.conftest import SAMPLES, run_fk

WHITE = (1.0, 1.0, 1.0)


def _bvh(folder, name: str, joints: int, frames: int, star: bool) -> str:
    """A BVH of ``joints`` joints, each a child of the root pointing out
    around a circle (``star``: long bones across every panel) or each
    the child of the one before (a chain), and ``frames`` frames."""
    lines = ["HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    for i in range(1, joints):
        if star:
            a = 2 * math.pi * i / joints
            lines += [f"JOINT j{i}", "{", f"OFFSET {10 * math.cos(a):.4f} {10 * math.sin(a):.4f} 0",
                      "End Site", "{", "OFFSET 0 0 0", "}", "}"]
        else:
            lines += [f"JOINT j{i}", "{", "OFFSET 0 1 0"]
    if not star:
        lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * (joints - 1)
    lines += ["}", "MOTION", f"Frames: {frames}", "Frame Time: 0.04"] + [f"{f % 7} 0 0" for f in range(frames)]
    path = folder / name
    path.write_text("\n".join(lines) + "\n")
    return path


def _refused(result, path) -> str:
    assert result.returncode == 2
    lines = result.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fk: error: {path}: "), lines
    return lines[0]


# -- what is counted ------------------------------------------------------------------------------------------

def test_a_capsule_spends_its_window_and_a_disc_its_stamp():
    work = limits.PlotWork()
    canvas = Canvas(100, 100, WHITE, False, work)
    canvas.capsules(np.array([[10.0, 50.0]]), np.array([[90.0, 50.0]]), 1.0, (0.0, 0.0, 0.0))
    # the columns within r + 1 of [10, 90], each tested over the window's rows
    columns = math.floor(90 + 1.0) - math.ceil(10 - 2.0) + 1
    assert work.strokes.spent == columns * raster_strokes._window_rows(1.0) > 0
    before = work.strokes.spent
    canvas.discs(np.array([[30.0, 30.0], [60.0, 60.0]]), 3.0, (0.0, 0.0, 0.0))
    assert work.strokes.spent - before == 2 * raster_strokes.disc_samples(1, 3.0) > 2 * 3 * 3
    assert work.fill.spent == 0 and work.labels.spent == 0


def test_strokes_over_the_limit_are_refused_before_anything_is_drawn(monkeypatch):
    monkeypatch.setattr(limits.LIMITS, "pixels", 1_000)
    canvas = Canvas(100, 100, WHITE, False, limits.PlotWork("sheet.bvh"))
    short = ("capsules", np.array([[10.0, 10.0]]), np.array([[20.0, 10.0]]), 1.0, (0.0, 0.0, 0.0), 1.0)
    # the discs go over: counted before the capsules are walked, so neither is
    dots = ("discs", np.full((200, 2), 50.0), 2.0, (0.0, 0.0, 0.0), 1.0)
    walked = []
    original = raster_strokes.capsule_pixels
    monkeypatch.setattr(raster_strokes, "capsule_pixels", lambda *a, **k: walked.append(1) or original(*a, **k))
    with pytest.raises(InputError) as refused:
        canvas.strokes([short, dots])
    assert refused.value.source == "sheet.bvh"
    assert refused.value.message.startswith("pixels tested for the strokes (bones, dots, traces), each overlap "
                                            "counted: ")
    assert refused.value.message.endswith(" is over fk's limit of 2,000 (2 x --max-pixels, which raises it)")
    assert walked == []
    assert (canvas.pixels == 255).all()


def test_one_allowance_is_spent_over_the_frames_of_a_plot(monkeypatch):
    monkeypatch.setattr(limits.LIMITS, "pixels", 5_000)
    work = limits.PlotWork()
    a, b = np.array([[10.0, 50.0]]), np.array([[90.0, 50.0]])
    one = None
    for _ in range(40):
        canvas = Canvas(100, 100, WHITE, False, work)
        try:
            canvas.capsules(a, b, 1.0, (0.0, 0.0, 0.0))
        except InputError:
            break
        one = one or work.strokes.spent
    assert one and work.strokes.spent == (10_000 // one) * one       # refused at the frame that went over


def test_grouping_labels_is_the_one_by_one_rule():
    """Each joint joins the first group whose first joint is within 1.5
    stroke widths (the rule as a plain loop), on random clusters."""
    rng = np.random.default_rng(7)
    for trial in range(30):
        points = rng.integers(0, 12, size=(rng.integers(1, 60), 2)) * rng.choice([1.0, 2.5])
        names = [f"j{k}" for k in range(len(points))]
        firsts, groups = [], []
        for j, p in enumerate(points):
            for g, k in enumerate(firsts):
                if math.hypot(*(p - points[k])) < 2.0 * 1.5:
                    groups[g].append(names[j])
                    break
            else:
                firsts.append(j)
                groups.append([names[j]])
        got_firsts, captions = labels.coincident_groups(points, names, 2.0)
        assert got_firsts == firsts
        assert captions == [", ".join(g) for g in groups]


# -- end to end -----------------------------------------------------------------------------------------------

def test_a_sheet_of_long_bones_is_refused_in_one_line_and_drawn_when_allowed(tmp_path):
    star = _bvh(tmp_path, "star.bvh", 100, 40, star=True)
    out = tmp_path / "sheet.png"
    options = ["--grid", "--size", "600x600", "-q", "-o", out]
    line = _refused(run_fk("plot", star, *options, "--max-pixels", "400000"), star)       # it tests some 1.2 M
    assert "pixels tested for the strokes (bones, dots, traces)" in line and "--max-pixels" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["star.bvh"]
    assert run_fk("plot", star, *options, "--max-pixels", "2000000").returncode == 0
    assert out.stat().st_size > 0


def test_a_gif_spends_one_allowance_for_all_its_frames(tmp_path):
    star = _bvh(tmp_path, "star.bvh", 200, 30, star=True)
    # a frame tests some 100,000, the 30 some 2.9 M: over 2 x 1.3 M, though the frames' pixels are not
    first = ["--frames", "0:0", "--size", "200x200", "-q"]
    assert run_fk("plot", star, *first, "--max-pixels", "1300000", "-o", tmp_path / "one.gif").returncode == 0
    line = _refused(run_fk("plot", star, "--size", "200x200", "-q", "--max-pixels", "1300000",
                           "-o", tmp_path / "all.gif"), star)
    assert "pixels tested for the strokes" in line
    assert not (tmp_path / "all.gif").exists()


def test_labels_of_many_joints_on_many_frames_are_refused_and_few_are_drawn(tmp_path):
    chain = _bvh(tmp_path, "chain.bvh", 300, 30, star=False)
    out = tmp_path / "sheet.png"
    options = ["--grid", "--labels", "--size", "800x600", "-q", "-o", out]
    line = _refused(run_fk("plot", chain, *options), chain)            # (the end site is a joint: 301)
    assert line.endswith("joint labels: the overlaps measured to place them, all frames: "
                         f"{30 * labels.labelling_work(301, 300):,} is over fk's limit of 100,000,000 "
                         "(--max-elements raises it)")
    assert not out.exists()
    assert run_fk("plot", chain, *options, "--max-elements", "1000000000").returncode == 0
    assert out.stat().st_size > 0


@pytest.mark.parametrize("args", [
    ["humanoid/humanoid.json", "-a", "humanoid/humanoid.angles.json", "--view", "front,side,top", "--labels"],
    ["gltf/CesiumMan/glTF-Binary/CesiumMan.glb", "--fps", "30", "--grid", "--labels"],
    ["bvh/cmu_01_01/01_01.bvh", "--size", "4096x4096", "--trace", "LeftHand,RightHand"],
])
def test_plots_of_real_files_stay_well_inside_the_limits(tmp_path, monkeypatch, args):
    made = []
    original = limits.PlotWork.__init__

    def kept(self, source=None):
        original(self, source)
        made.append(self)
    monkeypatch.setattr(limits.PlotWork, "__init__", kept)
    files = [str(SAMPLES / a) if "/" in a and not a.startswith("-") else a for a in args]
    assert run_fk("plot", *files, "-q", "-o", tmp_path / "p.png").returncode == 0
    (work,) = made
    assert 0 < work.strokes.spent < limits.STROKE_SAMPLES_PER_PIXEL * limits.LIMITS.pixels / 4
    assert work.labels.spent < limits.LIMITS.elements / 4


# -- texts: cut to what an image can show, and a bound on the glyphs rendered --------------------------------

def test_a_name_of_thousands_of_distinct_characters_renders_a_bounded_number_of_glyphs(tmp_path, monkeypatch):
    """A 120 kB hierarchy whose joint name holds 20,000 distinct CJK
    characters took 3.6 s to label (OpenImageIO renders each new glyph, some
    0.16 ms); a million distinct code points would take minutes."""
    import json

    from fkcore.raster import text

    name = "".join(chr(0x4E00 + k) for k in range(6000))
    hierarchy = tmp_path / "wide.json"
    hierarchy.write_text(json.dumps({"joints": [{"name": name, "offset": [0, 0, 0]},
                                                {"name": "b", "parent": name, "offset": [0, 1, 0]}]}))
    rendered = []
    original = text._render_glyph
    monkeypatch.setattr(text, "_render_glyph", lambda char, size: rendered.append((char, size)) or
                        original(char, size))
    text.clear_glyphs()
    try:
        done = run_fk("plot", hierarchy, "--labels", "-q", "-o", tmp_path / "p.png")
        assert done.returncode == 0, done.stderr
    finally:
        text.clear_glyphs()            # the stand-ins are this test's, not the next one's
    sizes = {size for _, size in rendered}
    # not every character of the name: at most the bound (and "?" for the rest) at each size
    counts = [sum(1 for _, s in rendered if s == size) for size in sizes]
    assert counts and max(counts) <= text.MAX_GLYPHS + 1 < len(name)


def test_texts_are_measured_and_drawn_up_to_their_cut(tmp_path, monkeypatch):
    from fkcore.raster import text

    measured = []
    original = text._Font.numbers
    monkeypatch.setattr(text._Font, "numbers", lambda self, s: measured.append(len(s)) or original(self, s))
    assert text.text_width("a" * 50_000, 11) == text.text_width("a" * text.MAX_TEXT_CHARS, 11)
    assert len(text.prefix_widths("a" * 50_000, 11)) == text.MAX_TEXT_CHARS + 1
    from fkcore.plot.canvas import shortened

    cut = shortened("a" * 50_000, 11, 1e9)                 # room for all, but longer than texts are drawn
    assert cut.endswith("...") and len(cut) <= text.MAX_TEXT_CHARS + 3
    assert max(measured) <= text.MAX_TEXT_CHARS


def test_the_drawn_joints_of_a_comb_of_undrawn_nodes_are_found_in_one_pass():
    """A chain of 3,000 undrawn nodes, each with a drawn leaf: walking up
    from each drawn joint to its nearest drawn ancestor was quadratic (some
    4.5 million steps here); the parents are now looked at once each."""
    from fkcore.plot import Figure

    n = 3000
    looked = [0]

    class Counted(np.ndarray):                      # counts what is read of the parents
        def __getitem__(self, key):
            looked[0] += 1
            return super().__getitem__(key)

        def tolist(self):
            looked[0] += len(self)
            return super().tolist()

    class Skeleton:                                 # what a Figure reads of a skeleton
        names = [f"n{k}" for k in range(2 * n)]
        n_joints = 2 * n
        parents = np.array([-1] + [2 * ((k - 1) // 2) for k in range(1, 2 * n)]).view(Counted)

    figure = Figure(Skeleton, {0} | set(range(1, 2 * n, 2)))     # the root and the leaves
    assert figure.parents.tolist() == [-1] + [0] * n              # the spine between is not drawn
    assert looked[0] <= 4 * n
