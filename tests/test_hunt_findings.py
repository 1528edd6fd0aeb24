"""Findings of a bug hunt after the formats redesign (fkcore/formats/<name>/),
one test (or a few) each; each failed before its fix. Every input is built
here, in a temporary folder.

The promises held to (README, "What fk promises"): bad input is exit 2 with
one ``fk: error: FILE: problem`` line, never exit 3; every glTF fk writes
passes the Khronos glTF-Validator and reads back; what fk writes keeps what
it was given (no mesh silently lost, no unit silently changed); no traceback
on stderr.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import validate_gltf
from tests.gltf_builder import Builder
from tests.hostile import assert_refused, run_in_process, run_subprocess

SKELETON = """\
    rel skel:skeleton = </Root/Skel>
    def Skeleton "Skel"
    {
        uniform token[] joints = ["a"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]
    }
"""


def _usd_with_mesh(path, mesh_body: str, meters_per_unit: float = 1.0):
    """A stage: a one-joint skeleton and an unbound Mesh prim ``/Root/m``."""
    path.write_text(f"""#usda 1.0
(
    defaultPrim = "Root"
    metersPerUnit = {meters_per_unit}
)
def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
{{
{SKELETON}
    def Mesh "m"
    {{
{mesh_body}
    }}
}}
""")
    return path


def _triangle_prim(b: Builder, indices=None, normals=None) -> dict:
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=float)
    attributes = {"POSITION": b.accessor(positions)}
    if normals is not None:
        attributes["NORMAL"] = b.accessor(np.asarray(normals, dtype=float))
    prim = {"attributes": attributes}
    if indices is not None:
        prim["indices"] = b.accessor(np.asarray(indices)[:, None], component=5123)
    return prim


def _add_mesh(b: Builder, prim: dict) -> int:
    b.doc.setdefault("meshes", []).append({"primitives": [prim]})
    return len(b.doc["meshes"]) - 1


def _assert_valid_gltf(path):
    report = validate_gltf(path)[0]
    errors = [m for m in report["messages"] if m["severity"] == 0]
    assert report["numErrors"] == 0, errors[:5]


# -- 1: a USD mesh with no points: exit 3 (internal error) -----------------------------
# fk mesh to glTF is new (fk's own writer: _Buffer.add's min/max reshape of an
# empty array); to USD and fk convert it was already so (_set_extent's min of
# an empty array). Before the redesign fk mesh wrote a valid .glb.

NO_POINTS = """\
        int[] faceVertexCounts = []
        int[] faceVertexIndices = []
        point3f[] points = []
"""


@pytest.mark.parametrize("command, suffix", [("mesh", ".glb"), ("mesh", ".gltf"), ("mesh", ".usda"),
                                             ("convert", ".glb"), ("convert", ".usda")])
def test_mesh_with_no_points_is_not_an_internal_error(tmp_path, command, suffix):
    source = _usd_with_mesh(tmp_path / "nopoints.usda", NO_POINTS)
    out = tmp_path / f"out{suffix}"
    outcome = run_in_process(command, source, "-o", out, cwd=tmp_path)
    assert outcome.code != 3, outcome.stderr.decode()
    if outcome.code == 2:
        assert_refused(outcome, "nopoints.usda")
        assert not out.exists()
    else:
        assert outcome.code == 0, outcome.stderr.decode()
        if suffix in (".glb", ".gltf"):
            _assert_valid_gltf(out)
        assert run_in_process("info", out, cwd=tmp_path).code == 0


# -- 2: a mesh with no faces: a glTF the validator refuses and fk cannot read ---------
# fk's glTF writer writes an indices accessor of count 0 on a bufferView of
# byteLength 0 (glTF: both at least 1). trimesh, before, left the mesh out.

def _zero_face_gltf(path, with_a_triangle=False):
    b = Builder()
    root = b.node(name="a", mesh=_add_mesh(b, _triangle_prim(b, indices=[0, 1])))     # 2 indices: no triangle
    if with_a_triangle:
        b.node(name="b", parent=root, mesh=_add_mesh(b, _triangle_prim(b)))
    return b.write_gltf(path)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_posed_mesh_without_faces_writes_valid_gltf(tmp_path, suffix):
    source = _zero_face_gltf(tmp_path / "zeroface.gltf", with_a_triangle=True)
    out = tmp_path / f"out{suffix}"
    outcome = run_in_process("mesh", source, "-o", out, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    assert "'a': skipped (no triangles)" in outcome.stderr.decode()       # left out, and said so
    _assert_valid_gltf(out)
    reread = run_in_process("info", out, cwd=tmp_path)
    assert reread.code == 0, reread.stderr.decode()


def test_a_file_whose_only_mesh_has_no_faces_is_refused_saying_why(tmp_path):
    source = _zero_face_gltf(tmp_path / "zeroface.gltf")
    line = assert_refused(run_in_process("mesh", source, "-o", tmp_path / "out.glb", cwd=tmp_path),
                          str(source), "no meshes to pose", "no triangles")
    assert not (tmp_path / "out.glb").exists(), line


def test_converted_mesh_without_faces_writes_valid_gltf(tmp_path):
    source = _usd_with_mesh(tmp_path / "noface.usda", """\
        int[] faceVertexCounts = []
        int[] faceVertexIndices = []
        point3f[] points = [(0, 0, 9)]
""")
    out = tmp_path / "out.glb"
    outcome = run_in_process("convert", source, "-o", out, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    _assert_valid_gltf(out)


# -- 3: a joint named "Skel" with link geometry overwrites the Skeleton prim ----------
# formats/usd/writer.py::write puts meshes at /<Root>/<name>, beside /<Root>/Skel,
# deduplicating names among meshes only: the Mesh "Skel" replaces the Skeleton.

def test_link_geometry_named_like_the_skeleton_prim_keeps_the_skeleton(tmp_path):
    source = tmp_path / "skel.json"
    source.write_text(json.dumps({"format": "fk-hierarchy", "version": 1, "joints": [
        {"name": "Skel", "parent": None, "offset": [0, 0, 0], "rotate": "ypr", "geometry": {"shape": "box"}},
        {"name": "b", "parent": "Skel", "offset": [0, 1, 0], "rotate": "ypr"},
        {"name": "c", "parent": "b", "offset": [0, 1, 0]}]}))
    out = tmp_path / "skel.usda"
    assert run_in_process("convert", source, "-o", out, cwd=tmp_path).code == 0
    reread = run_in_process("info", out, cwd=tmp_path)
    assert reread.code == 0, reread.stderr.decode()          # was: "has no UsdSkel Skeleton"
    assert b"3 joints" in reread.stdout

    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out))
    assert len([p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]) == 1


# -- 4: fk mesh to USD: names that sanitise alike keep only the last mesh -------------
# formats/usd/writer.py::write_meshes puts each mesh at /fk/<prim_name(name)>
# and does not make them unique (write, for fk convert, does): "a b", "a/b"
# and "a_b" all become /fk/a_b, and two of the three meshes are lost.

def test_posed_meshes_whose_names_sanitise_alike_are_all_written(tmp_path):
    b = Builder()
    root = b.node(name="a b", mesh=_add_mesh(b, _triangle_prim(b, indices=[0, 1, 2])))
    b.node(root, name="a/b", mesh=_add_mesh(b, _triangle_prim(b, indices=[0, 2, 1])))
    b.node(root, name="a_b", mesh=_add_mesh(b, _triangle_prim(b, indices=[1, 2, 0])))
    source = b.write_gltf(tmp_path / "names.gltf")
    out = tmp_path / "out.usda"
    outcome = run_in_process("mesh", source, "--split", "-o", out, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()

    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(out))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(meshes) == 3, [str(p.GetPath()) for p in meshes]


# -- 5: zero-length normals reach glTF files ------------------------------------------
# A node scaled to zero along one axis (valid glTF) collapses its normals to
# zero (the cofactor of a singular matrix); the writer stores them, and the
# validator refuses NORMAL vectors that are not unit length.

def test_collapsed_normals_do_not_make_invalid_gltf(tmp_path):
    b = Builder()
    prim = _triangle_prim(b, normals=[[0, 0, 1]] * 3)
    b.node(name="flat", mesh=_add_mesh(b, prim), scale=[1, 1, 0])
    source = b.write_gltf(tmp_path / "flat.gltf")
    out = tmp_path / "out.glb"
    outcome = run_in_process("mesh", source, "-o", out, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    _assert_valid_gltf(out)


# -- 6: a traceback on stderr writing OBJ, PLY or STL ---------------------------------
# formats/meshfiles/trimesh_writer.py::encode concatenates meshes with and
# without normals; trimesh then computes the missing ones and, without scipy,
# logs "unable to use sparse matrix, falling back!" with a whole traceback.

@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl"])
def test_mesh_files_from_parts_with_and_without_normals_print_no_traceback(tmp_path, suffix):
    b = Builder()
    root = b.node(name="with", mesh=_add_mesh(b, _triangle_prim(b, indices=[0, 1, 2], normals=[[0, 0, 1]] * 3)))
    b.node(root, name="without", mesh=_add_mesh(b, _triangle_prim(b, indices=[0, 1, 2])))
    source = b.write_gltf(tmp_path / "mixed.gltf")
    outcome = run_subprocess("mesh", source, "-q", "-o", tmp_path / f"out{suffix}", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    assert outcome.stderr == b"", outcome.stderr.decode()[:500]


# -- 7: a metersPerUnit fk names as "0.5 m" is read back as metres ---------------------
# formats/usd/reader.py::_length_unit names a unit outside the table
# "<number> m"; fk convert writes it into JSON; Scene.__post_init__ maps only
# the table's names, so the JSON is read as metres and fk mesh and fk convert
# then write metersPerUnit = 1: the model silently grows twice as large.

def test_length_unit_fk_writes_reads_back_as_the_same_unit(tmp_path):
    source = tmp_path / "half.usda"
    source.write_text("""#usda 1.0
(
    defaultPrim = "Root"
    metersPerUnit = 0.5
)
def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
{
    rel skel:skeleton = </Root/Skel>
    def Skeleton "Skel"
    {
        uniform token[] joints = ["a", "a/b"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
        uniform matrix4d[] restTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)), ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]
    }
}
""")
    hierarchy = tmp_path / "half.json"
    assert run_in_process("convert", source, "-o", hierarchy, cwd=tmp_path).code == 0
    for command, out in (("mesh", tmp_path / "posed.usda"), ("convert", tmp_path / "back.usda")):
        outcome = run_in_process(command, hierarchy, "-o", out, cwd=tmp_path)
        assert outcome.code == 0, outcome.stderr.decode()

        from pxr import Usd, UsdGeom

        assert UsdGeom.GetStageMetersPerUnit(Usd.Stage.Open(str(out))) == pytest.approx(0.5), command


# -- 8: refusing a sheared joint for USD output blames glTF ---------------------------
# formats/base.py::require_trs says "which glTF TRS cannot hold" whatever the
# target; the USD writer (SkelAnimation: translations, rotations, scales)
# calls it too (for the frames of an animation).

def test_refusing_shear_for_usd_output_does_not_name_gltf(tmp_path):
    source = tmp_path / "shear.usda"
    source.write_text("""#usda 1.0
(
    defaultPrim = "Root"
)
def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
{
    rel skel:skeleton = </Root/Skel>
    def Skeleton "Skel"
    {
        uniform token[] joints = ["a"]
        uniform matrix4d[] bindTransforms = [((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]
        uniform matrix4d[] restTransforms = [((1,0.5,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))]
    }
}
""")
    angles = tmp_path / "turn.angles.json"
    angles.write_text(json.dumps({"units": "deg", "frames": [{"a": [0, 0, 0]}, {"a": [10, 0, 0]}]}))
    outcome = run_in_process("convert", source, "-a", angles, "-o", tmp_path / "out.usda", cwd=tmp_path)
    line = assert_refused(outcome, "shear.usda")
    assert "glTF" not in line, line


# -- 9: triangle shades outside 0..1, or not numbers, wrap around 8 bits ---------------
# raster/surface.py::Canvas.triangles cast level = old * keep + shade * 255
# to uint8 unclipped: a shade of 1.5 wrapped to a dark level, NaN (a mesh
# scaled by 1e300: its face normals overflow, fk plot --mesh) cast with a
# RuntimeWarning on stderr to whatever the platform gives. Strokes' colours
# are clipped to 0..1 (surface._levels); so are shades now, and a triangle
# whose shade is not a number draws nothing, as one whose corners are not.

def test_triangle_shades_are_clipped_and_not_a_number_draws_nothing():
    import warnings

    from fkcore.raster.surface import Canvas

    square = np.array([[[2, 2], [14, 2], [2, 14]], [[14, 2], [14, 14], [2, 14]]], dtype=float)
    for shade, expected in (([1.5, 2.0, 1.0], [255, 255, 255]), ([-0.5, 0.0, 0.25], [0, 0, 64])):
        canvas = Canvas(16, 16, (0.5, 0.5, 0.5), transparent=False)
        canvas.triangles(square, [shade, shade])
        assert canvas.image8()[8, 8].tolist() == expected, shade
    canvas = Canvas(16, 16, (0.5, 0.5, 0.5), transparent=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")              # nothing said on stderr
        canvas.triangles(square, [[np.nan, 0.2, 0.2], [0.2, 0.2, 0.2]])
    image = canvas.image8()
    assert image[4, 4].tolist() == [128, 128, 128]          # the NaN triangle's inside: background
    assert image[12, 12].tolist() == [51, 51, 51]           # the other one's
