"""Hostile USD stages: each is refused with one line naming the file and
the prim or attribute, exit 2, nothing on stdout, nothing written.

Every stage starts from BASE (a valid skinned, animated, blend-shaped
stage) with one thing broken; path cases build sublayers, references,
payloads, clips and packages that leave the input's folder.
"""

from __future__ import annotations

import os
import zipfile

import pytest

from tests.hostile import assert_refused, run_in_process, run_subprocess, snapshot

BASE = """#usda 1.0
(
    defaultPrim = "Root"
    startTimeCode = 0
    endTimeCode = 2
    upAxis = "Y"
)

def SkelRoot "Root" (
    prepend apiSchemas = ["SkelBindingAPI"]
)
{
    rel skel:skeleton = </Root/Skel>

    def Skeleton "Skel" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        uniform token[] joints = ["A", "A/B"]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        rel skel:animationSource = </Root/Skel/Anim>

        def SkelAnimation "Anim"
        {
            uniform token[] joints = ["A", "A/B"]
            float3[] translations.timeSamples = {
                0: [(0, 0, 0), (0, 1, 0)],
                2: [(0, 0, 0), (0, 1, 0)],
            }
            quatf[] rotations = [(1, 0, 0, 0), (1, 0, 0, 0)]
            half3[] scales = [(1, 1, 1), (1, 1, 1)]
            uniform token[] blendShapes = ["smile"]
            float[] blendShapeWeights.timeSamples = {
                0: [0],
                2: [1],
            }
        }
    }

    def Mesh "Mesh" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        int[] faceVertexCounts = [3, 3]
        int[] faceVertexIndices = [0, 1, 2, 0, 2, 3]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
        int[] primvars:skel:jointIndices = [0, 0, 1, 1] (
            elementSize = 1
            interpolation = "vertex"
        )
        float[] primvars:skel:jointWeights = [1, 1, 1, 1] (
            elementSize = 1
            interpolation = "vertex"
        )
        matrix4d primvars:skel:geomBindTransform = ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))
        uniform token[] skel:blendShapes = ["smile"]
        rel skel:blendShapeTargets = </Root/Mesh/Smile>

        def BlendShape "Smile"
        {
            uniform vector3f[] offsets = [(0, 0.5, 0)]
            uniform int[] pointIndices = [2]
        }
    }
}
"""

I4 = "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))"
Z4 = "((0,0,0,0),(0,0,0,0),(0,0,0,0),(0,0,0,0))"
REST = f"[{I4}, ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]"
SKEL_ONLY = f"""#usda 1.0
def Skeleton "Victim" {{
    uniform token[] joints = ["V"]
    uniform matrix4d[] restTransforms = [{I4}]
}}
"""
CLIP_STAGE = """#usda 1.0
def "C" (
    clips = {
        dictionary default = {
            asset[] assetPaths = [@../victim.usda@]
            string primPath = "/Victim"
            double2[] active = [(0, 0)]
        }
    }
)
{
}
"""
VARIANT_STAGE = """#usda 1.0
def "V" (
    variants = {
        string v = "a"
    }
    prepend variantSets = "v"
)
{
    variantSet "v" = {
        "a" (
            references = @../victim.usda@</Victim>
        ) {
        }
    }
}
"""
# composing it makes USD print a warning: the reference names a prim its layer lacks
WARNING_STAGE = '#usda 1.0\ndef "X" (\n    references = @./other.usda@</Missing>\n)\n{\n}\n'


def broken(old: str, new: str) -> str:
    assert old in BASE, old
    return BASE.replace(old, new, 1)


# (id, text of case.usda, command, what the line must name)
VALUE_CASES = [
    ("zero-bind-transform", broken("uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)),",
                                   f"uniform matrix4d[] bindTransforms = [{Z4},"),
     "mesh", ["/Root/Mesh", "bindTransforms[0]", "singular"]),
    ("zero-geom-bind", broken(f"matrix4d primvars:skel:geomBindTransform = {I4}",
                              f"matrix4d primvars:skel:geomBindTransform = {Z4}"),
     "mesh", ["/Root/Mesh", "geomBindTransform", "singular"]),
    ("nan-geom-bind", broken(f"matrix4d primvars:skel:geomBindTransform = {I4}",
                             "matrix4d primvars:skel:geomBindTransform = ((nan,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))"),
     "mesh", ["/Root/Mesh", "geomBindTransform", "non-finite"]),
    ("element-size-0", BASE.replace("elementSize = 1", "elementSize = 0"), "mesh", ["/Root/Mesh", "elementSize 0"]),
    ("element-size-negative", BASE.replace("elementSize = 1", "elementSize = -3"), "mesh",
     ["/Root/Mesh", "elementSize -3"]),
    ("negative-face-count", broken("int[] faceVertexCounts = [3, 3]", "int[] faceVertexCounts = [-3, 9]"), "mesh",
     ["/Root/Mesh", "faceVertexCounts[0] is -3"]),
    ("face-counts-do-not-add-up", broken("int[] faceVertexCounts = [3, 3]", "int[] faceVertexCounts = [3, 4]"),
     "mesh", ["/Root/Mesh", "faceVertexCounts add up to 7"]),
    ("face-index-past-points", broken("[0, 1, 2, 0, 2, 3]", "[0, 1, 2, 0, 2, 4]"), "mesh",
     ["/Root/Mesh", "faceVertexIndices[5] is 4"]),
    ("negative-face-index", broken("[0, 1, 2, 0, 2, 3]", "[0, 1, 2, 0, 2, -1]"), "mesh",
     ["/Root/Mesh", "faceVertexIndices[5] is -1"]),
    ("float-face-counts", broken("int[] faceVertexCounts = [3, 3]", "float[] faceVertexCounts = [3.5, 2.5]"),
     "mesh", ["/Root/Mesh", "faceVertexCounts"]),
    ("joint-index-negative", broken("int[] primvars:skel:jointIndices = [0, 0, 1, 1]",
                                    "int[] primvars:skel:jointIndices = [0, 0, -1, 1]"),
     "mesh", ["/Root/Mesh", "joint index -1"]),
    ("joint-index-past-joints", broken("int[] primvars:skel:jointIndices = [0, 0, 1, 1]",
                                       "int[] primvars:skel:jointIndices = [0, 0, 9, 1]"),
     "mesh", ["/Root/Mesh", "joint index 9"]),
    ("ragged-blend-shape-weights", broken("2: [1],", "2: [1, 0.5, 0.25],"), "mesh",
     ["/Root/Skel/Anim", "blendShapeWeights at time 2", "3 weights for 1"]),
    ("blend-offsets-for-other-points", broken("uniform int[] pointIndices = [2]",
                                              "uniform int[] pointIndices = [2, 3]"),
     "mesh", ["/Root/Mesh", "/Root/Mesh/Smile", "1 offsets for 2 points"]),
    ("blend-point-index-past-points", broken("uniform int[] pointIndices = [2]", "uniform int[] pointIndices = [40]"),
     "mesh", ["/Root/Mesh", "/Root/Mesh/Smile", "point index"]),
    ("blend-point-index-twice", broken("uniform vector3f[] offsets = [(0, 0.5, 0)]\n            uniform int[] pointIndices = [2]",
                                       "uniform vector3f[] offsets = [(0, 0.5, 0), (0, 1, 0)]\n"
                                       "            uniform int[] pointIndices = [2, 2]"),
     "mesh", ["/Root/Mesh/Smile", "twice"]),
    ("rest-transforms-count", broken(f"uniform matrix4d[] restTransforms = {REST}",
                                     f"uniform matrix4d[] restTransforms = [{I4}]"),
     "pose", ["/Root/Skel", "restTransforms holds 1 matrices for 2 joints"]),
    ("duplicate-joint", BASE.replace('joints = ["A", "A/B"]', 'joints = ["A", "A"]', 1), "pose",
     ["/Root/Skel", "'A' is listed twice"]),
    ("absolute-joint-path", BASE.replace('joints = ["A", "A/B"]', 'joints = ["/A", "/A/B"]', 1), "pose",
     ["/Root/Skel", "joint '/A' is not a relative prim path"]),
    ("dotdot-joint-path", BASE.replace('joints = ["A", "A/B"]', 'joints = ["A", "A/../B"]', 1), "pose",
     ["/Root/Skel", "'A/../B'"]),
    ("empty-joint-path", BASE.replace('joints = ["A", "A/B"]', 'joints = ["A", ""]', 1), "pose",
     ["/Root/Skel", "joint ''"]),
    ("joints-not-tokens", BASE.replace('uniform token[] joints = ["A", "A/B"]', "uniform int[] joints = [1, 2]", 1),
     "pose", ["/Root/Skel", "joints is int[], not token[]"]),
    ("duplicate-animation-joint", broken('uniform token[] joints = ["A", "A/B"]\n            float3[]',
                                         'uniform token[] joints = ["A", "A"]\n            float3[]'),
     "pose", ["/Root/Skel/Anim", "'A' is listed twice"]),
    ("nan-rest-transform", broken(f"uniform matrix4d[] restTransforms = [{I4},",
                                  "uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(nan,0,0,1)),"),
     "pose", ["/Root/Skel", "restTransforms holds non-finite"]),
    ("inf-skeleton-xform", broken('rel skel:animationSource = </Root/Skel/Anim>',
                                  'rel skel:animationSource = </Root/Skel/Anim>\n'
                                  '        double3 xformOp:translate = (inf, 0, 0)\n'
                                  '        uniform token[] xformOpOrder = ["xformOp:translate"]'),
     "pose", ["/Root/Skel", "world transform", "not finite"]),
    ("nan-translation-sample", broken("2: [(0, 0, 0), (0, 1, 0)],", "2: [(0, 0, 0), (0, nan, 0)],"), "pose",
     ["/Root/Skel/Anim", "translations hold non-finite"]),
    ("translations-wrong-count", broken("2: [(0, 0, 0), (0, 1, 0)],", "2: [(0, 0, 0)],"), "pose",
     ["/Root/Skel/Anim", "translations at time 2 hold 1 values for 2 joints"]),
    ("end-before-start", broken("endTimeCode = 2", "endTimeCode = -5"), "pose", ["endTimeCode -5 is before"]),
    ("zero-meters-per-unit", broken('upAxis = "Y"', 'upAxis = "Y"\n    metersPerUnit = 0'), "pose",
     ["metersPerUnit is 0"]),
    ("nan-points", broken("(1, 1, 0), (0, 1, 0)]", "(1, nan, 0), (0, 1, 0)]"), "mesh",
     ["/Root/Mesh: points hold non-finite"]),
    ("points-of-strings", broken("point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]",
                                 'string[] points = ["a", "b", "c", "d"]'),
     "mesh", ["/Root/Mesh: points"]),
    ("syntax-error", broken("int[] faceVertexCounts = [3, 3]", "int[] faceVertexCounts = [3, 3"), "pose",
     ["not a USD file, or a broken one", "case.usda:", "parse error"]),
]


def _run(tmp_path, command, path, *extra):
    out = tmp_path / "out" / "posed.usda"
    args = [command, path, *extra] + (["-o", out, "--time", "1"] if command == "mesh" else [])
    return run_in_process(*args)


@pytest.mark.parametrize("text, command, names", [c[1:] for c in VALUE_CASES], ids=[c[0] for c in VALUE_CASES])
def test_hostile_values_are_refused(tmp_path, text, command, names):
    path = tmp_path / "case.usda"
    path.write_text(text)
    (tmp_path / "out").mkdir()
    before = snapshot(tmp_path)
    outcome = _run(tmp_path, command, path)
    assert_refused(outcome, str(path), *names)
    assert snapshot(tmp_path) == before


def test_the_base_stage_is_good(tmp_path):
    """The hostile cases break one thing each of a stage that works."""
    path = tmp_path / "case.usda"
    path.write_text(BASE)
    (tmp_path / "out").mkdir()
    outcome = _run(tmp_path, "mesh", path)
    assert outcome.code == 0, outcome.stderr
    assert run_in_process("pose", path).code == 0


# -- paths that leave the input's folder ----------------------------------------------------

def _victim(tmp_path):
    victim = tmp_path / "victim.usda"
    victim.write_text(SKEL_ONLY)
    return victim


def _layer(arc: str) -> str:
    if arc.startswith("subLayers"):
        return f"#usda 1.0\n(\n    {arc}\n)\n"
    return f'#usda 1.0\ndef "X" (\n    {arc}\n)\n{{\n}}\n'


def _usdz_case(arc):
    """A usdz package (stored, as the format requires) whose root layer has ``arc``."""
    def build(tmp_path):
        victim = _victim(tmp_path)
        (tmp_path / "in").mkdir()
        path = tmp_path / "in" / "case.usdz"
        with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
            z.writestr("root.usda", _layer(arc.format(victim=victim)))
        return path
    return build


def _in_folder(text_of, name="case.usda"):
    """case.usda (or .usdc) in tmp/in, the victim in tmp."""
    def build(tmp_path):
        victim = _victim(tmp_path)
        inner = tmp_path / "in"
        inner.mkdir()
        path = inner / name
        text = text_of(victim)
        if name.endswith(".usdc"):
            from pxr import Sdf

            (tmp_path / "src.usda").write_text(text)
            Sdf.Layer.FindOrOpen(str(tmp_path / "src.usda")).Export(str(path))
            (tmp_path / "src.usda").unlink()
        else:
            path.write_text(text)
        return path
    return build


def _nested(tmp_path):
    _victim(tmp_path)
    inner = tmp_path / "in"
    inner.mkdir()
    (inner / "sub.usda").write_text(_layer("subLayers = [@../victim.usda@]"))
    (inner / "case.usda").write_text(_layer("subLayers = [@./sub.usda@]"))
    return inner / "case.usda"


def _symlink(tmp_path):
    victim = _victim(tmp_path)
    inner = tmp_path / "in"
    inner.mkdir()
    os.symlink(victim, inner / "looks_local.usda")
    (inner / "case.usda").write_text(_layer("subLayers = [@./looks_local.usda@]"))
    return inner / "case.usda"


def _nested_package(tmp_path):
    victim = _victim(tmp_path)
    inner = tmp_path / "in"
    inner.mkdir()
    nested = tmp_path / "nested.usdz"
    with zipfile.ZipFile(nested, "w", zipfile.ZIP_STORED) as z:
        z.writestr("inner.usda", _layer(f"subLayers = [@{victim}@]"))
    path = inner / "case.usdz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("root.usda", _layer("subLayers = [@./nested.usdz@]"))
        z.write(nested, "nested.usdz")
    nested.unlink()
    return path


PATH_CASES = [
    ("usdz-sublayer-absolute", _usdz_case("subLayers = [@{victim}@]"), "outside the input's folder"),
    ("usdz-sublayer-dotdot", _usdz_case("subLayers = [@../victim.usda@]"), "outside its package"),
    ("usdz-reference-absolute", _usdz_case("references = @{victim}@</Victim>"), "outside the input's folder"),
    ("usdz-payload-absolute", _usdz_case("payload = @{victim}@</Victim>"), "outside the input's folder"),
    ("usdc-sublayer-dotdot", _in_folder(lambda v: _layer("subLayers = [@../victim.usda@]"), "case.usdc"),
     "outside the input's folder"),
    ("usda-reference-absolute", _in_folder(lambda v: _layer(f"references = @{v}@</Victim>")),
     "outside the input's folder"),
    ("usda-dotdot-inside-path", _in_folder(lambda v: _layer("references = @./x/../../victim.usda@</Victim>")),
     "outside the input's folder"),
    ("usda-nested-layer", _nested, "outside the input's folder"),
    ("symlink-out-of-the-folder", _symlink, "outside the input's folder"),
    ("package-in-a-package", _nested_package, "outside the input's folder"),
    ("value-clip", _in_folder(lambda v: CLIP_STAGE), "outside the input's folder"),
    ("variant-reference", _in_folder(lambda v: VARIANT_STAGE), "outside the input's folder"),
    ("missing-sublayer", _in_folder(lambda v: _layer("subLayers = [@./nowhere.usda@]")), "does not exist"),
]


@pytest.mark.parametrize("build, message", [c[1:] for c in PATH_CASES], ids=[c[0] for c in PATH_CASES])
def test_paths_out_of_the_folder_are_refused(tmp_path, build, message):
    path = build(tmp_path)
    before = snapshot(tmp_path)
    outcome = run_in_process("pose", path)
    assert_refused(outcome, str(path), message)
    assert snapshot(tmp_path) == before


def test_allow_external_assets_reads_them(tmp_path):
    path = _usdz_case("subLayers = [@{victim}@]")(tmp_path)
    outcome = run_in_process("pose", path, "--allow-external-assets")
    assert outcome.code == 0, outcome.stderr
    assert b"0,V,0.0,0.0,0.0" in outcome.stdout


def test_a_fifo_named_as_a_layer_is_refused_without_waiting(tmp_path):
    inner = tmp_path / "in"
    inner.mkdir()
    os.mkfifo(inner / "pipe.usda")
    (inner / "case.usda").write_text(_layer("subLayers = [@./pipe.usda@]"))
    outcome = run_subprocess("pose", inner / "case.usda", timeout=60)
    assert_refused(outcome, str(inner / "case.usda"), "not a regular file")


# -- limits, in a child process with a memory cap ---------------------------------------------

def test_a_stage_ending_at_time_code_1e7_is_refused_before_allocating(tmp_path):
    path = tmp_path / "case.usda"
    path.write_text(broken("endTimeCode = 2", "endTimeCode = 10000000"))
    before = snapshot(tmp_path)
    outcome = run_subprocess("pose", path, "--max-frames", "1000000", timeout=60, memory_mib=2000)
    assert_refused(outcome, str(path), "time codes 0 to 1e+07", "--max-frames")
    assert snapshot(tmp_path) == before


def test_points_over_the_element_limit_are_refused(tmp_path):
    path = tmp_path / "case.usda"
    path.write_text(broken("rel skel:animationSource = </Root/Skel/Anim>", ""))      # 4 points, nothing else > 3
    (tmp_path / "out").mkdir()
    before = snapshot(tmp_path)
    outcome = run_subprocess("mesh", path, "--time", "1", "-o", tmp_path / "out" / "x.usda", "--max-elements", "3",
                             timeout=60, memory_mib=2000)
    assert_refused(outcome, str(path), "/Root/Mesh: points", "--max-elements")
    assert snapshot(tmp_path) == before


# -- what the line says, and nothing before it ----------------------------------------------

def test_usd_warnings_do_not_precede_the_error_line(tmp_path):
    """USD prints a 'Warning:' composing this stage, before fk finds no
    skeleton in it: fk's line is alone on stderr."""
    (tmp_path / "other.usda").write_text('#usda 1.0\ndef "Here" {\n}\n')
    path = tmp_path / "case.usda"
    path.write_text(WARNING_STAGE)
    outcome = run_subprocess("pose", path, timeout=60)
    assert_refused(outcome, str(path), "has no UsdSkel Skeleton")
    assert b"Warning" not in outcome.stderr


def test_the_pass_through_shows_the_library_output(tmp_path):
    """fk --debug passes on what USD printed, before fk's line, with the
    same exit code."""
    (tmp_path / "other.usda").write_text('#usda 1.0\ndef "Here" {\n}\n')
    path = tmp_path / "case.usda"
    path.write_text(WARNING_STAGE)
    outcome = run_subprocess("pose", path, "--debug", timeout=60)
    assert outcome.code == 2
    assert b"Warning" in outcome.stderr and outcome.error_lines[-1].startswith("fk: error: ")
