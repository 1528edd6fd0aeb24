"""The one format registry: every format a package behind one interface,
every suffix list derived from the table, format state kept inside its
format, one mesh type, one TRS and quaternion-order helper."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fkcore import formats, transforms
from fkcore.formats.base import Format, FormatBase
from fkcore.meshes import Mesh, merge
from tests.conftest import ROOT, SAMPLES, run_fk

PROTOCOL_METHODS = [name for name, value in vars(Format).items() if callable(value) and not name.startswith("_")]


@pytest.mark.parametrize("entry", formats.REGISTRY, ids=lambda e: e.name)
def test_every_registered_format_is_a_package_with_the_whole_interface(entry):
    fmt = formats.get(entry.name)
    assert fmt.name == entry.name
    assert Path(inspect.getfile(type(fmt))).name == "__init__.py"          # a package, not a module
    for name in PROTOCOL_METHODS:
        ours, protocol = inspect.signature(getattr(fmt, name)), inspect.signature(getattr(Format, name))
        assert list(ours.parameters) == list(protocol.parameters)[1:], (entry.name, name)
    if entry.reads:
        assert type(fmt).read is not FormatBase.read, f"{entry.name} registers reads it cannot do"
    if entry.hierarchies or entry.animations:
        assert type(fmt).write is not FormatBase.write, f"{entry.name} registers writes it cannot do"
    if entry.meshes:
        assert type(fmt).write_meshes is not FormatBase.write_meshes


def test_the_roles_hold_what_the_commands_offer():
    assert formats.suffixes("reads") == (".json", ".gltf", ".glb", ".usd", ".usda", ".usdc", ".usdz", ".urdf", ".bvh")
    assert formats.suffixes("meshes") == (".glb", ".gltf", ".obj", ".ply", ".stl", ".usda", ".usdc", ".usdz")
    assert set(formats.suffixes("animations")) <= set(formats.suffixes("meshes"))
    assert set(formats.suffixes("text")) == {".json", ".gltf", ".obj", ".usda", ".bvh"}


@pytest.mark.parametrize("command, role", [("mesh", "meshes"), ("convert", "hierarchies")])
def test_the_commands_name_the_registry_suffixes_when_refusing_one(tmp_path, command, role):
    r = run_fk(command, SAMPLES / "arm4" / "arm4.json", "-o", tmp_path / "x.nope")
    line = r.stderr.decode()
    assert r.returncode == 2
    for suffix in formats.suffixes(role):
        assert suffix.lstrip(".") in line, (suffix, line)
    r = run_fk(command, SAMPLES / "arm4" / "arm4.json", "--to", "nope", "-o", "-")
    assert r.returncode == 2 and formats.names(role) in r.stderr.decode()


def test_input_format_choices_and_the_hierarchy_help_come_from_the_registry():
    text = run_fk("pose", "--help").stdout.decode()
    assert "{" + ",".join(formats.INPUT_FORMATS) + "}" in text
    for entry in formats.REGISTRY:
        if entry.reads:
            assert entry.label in " ".join(text.split())


@pytest.mark.parametrize("path", [
    "arm4/arm4.json", "gltf/CesiumMan/glTF-Binary/CesiumMan.glb", "gltf/SimpleSkin/glTF-Embedded/SimpleSkin.gltf",
    "usd/openusd/testUsdSkelBakeSkinning/lbs.usda"])
def test_each_format_knows_its_own_content(path):
    data = (SAMPLES / path).read_bytes()
    assert formats.sniff(data) == Path(path).suffix.lstrip(".")
    others = [e for e in formats.REGISTRY if e.reads and Path(path).suffix not in e.reads]
    assert all(formats.get(e.name).sniff(data) is None for e in others)


# -- format state stays inside its format ------------------------------------------

def _python_files(*folders):
    for folder in folders:
        yield from (p for p in (ROOT / folder).rglob("*.py"))


def _outside_formats():
    return [p for p in _python_files("cli", "fkcore") if "formats" not in p.relative_to(ROOT).parts]


@pytest.mark.parametrize("path", _outside_formats(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_code_outside_the_formats_reads_format_state_or_asks_which_format(path):
    tree = ast.parse(path.read_text("utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in ("state", "metadata", "origin") and \
                isinstance(node.value, ast.Name) and node.value.id in ("scene", "part", "mesh"):
            if path.name in ("scene.py", "meshes.py"):
                continue          # where the fields are declared
            pytest.fail(f"{path.name}:{node.lineno} reads {node.value.id}.{node.attr}")
        if isinstance(node, ast.Compare) and isinstance(node.left, ast.Attribute) and node.left.attr == "format" \
                and any(isinstance(c, ast.Constant) and isinstance(c.value, str) for c in node.comparators):
            pytest.fail(f"{path.name}:{node.lineno} tests which format a scene is")


def test_a_format_package_reads_no_other_formats_state():
    for entry in formats.REGISTRY:
        folder = ROOT / "fkcore" / "formats" / entry.name
        for path in folder.rglob("*.py"):
            text = path.read_text("utf-8")
            for other in formats.REGISTRY:
                if other.name != entry.name and other.reads:
                    assert f"formats.{other.name}.state" not in text and f"..{other.name}.state" not in text, path


def test_a_scene_has_typed_state_and_no_metadata_dict():
    import fkcore

    for path in ("arm4/arm4.json", "gltf/CesiumMan/glTF-Binary/CesiumMan.glb",
                 "usd/openusd/testUsdSkelBakeSkinning/lbs.usda"):
        scene = fkcore.load(SAMPLES / path)
        assert not hasattr(scene, "metadata")
        assert type(scene.state).__module__.startswith(f"fkcore.formats.{scene.format}.")


def test_meters_per_unit_follows_the_length_unit_unless_the_file_states_it():
    import fkcore
    from fkcore.scene import Scene

    sk = fkcore.load(SAMPLES / "arm4" / "arm4.json").skeleton
    assert Scene(sk, "x", "json", length_unit="cm").meters_per_unit == 0.01
    assert Scene(sk, "x", "json").meters_per_unit == 1.0
    assert Scene(sk, "x", "usd", length_unit="cm", meters_per_unit=0.5).meters_per_unit == 0.5


# -- one mesh type -----------------------------------------------------------------

def _square(name, shift, corner_normals=False):
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) + shift
    mesh = Mesh(name, positions, np.array([[0, 1, 2], [0, 2, 3]]), polygons=(np.array([4]), np.array([0, 1, 2, 3])))
    if corner_normals:
        mesh.corner_normals, mesh.corner_points = np.tile([0.0, 0.0, 1.0], (4, 1)), np.array([0, 1, 2, 3])
    else:
        mesh.normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    return mesh


def test_merging_keeps_vertex_order_and_renumbers_faces_and_polygons():
    a, b = _square("a", 0.0), _square("b", 5.0)
    m = merge([a, b], "ab")
    assert np.array_equal(m.positions, np.concatenate([a.positions, b.positions]))
    assert np.array_equal(m.faces[2:], b.faces + 4)
    counts, indices = m.face_lists()
    assert counts.tolist() == [4, 4] and indices.tolist() == [0, 1, 2, 3, 4, 5, 6, 7]
    assert m.normals.shape == (8, 3) and m.corner_normals is None


def test_merging_corner_normals_keeps_them_per_corner_and_mixed_kinds_drop_them():
    a, b = _square("a", 0.0, corner_normals=True), _square("b", 5.0, corner_normals=True)
    m = merge([a, b], "ab")
    assert m.normals is None and m.corner_normals.shape == (8, 3) and m.corner_points.tolist() == list(range(8))
    mixed = merge([a, _square("c", 1.0)], "ac")
    assert mixed.normals is None and mixed.corner_normals is None


def test_a_posed_mesh_is_static_and_keeps_its_faces():
    skinned = _square("s", 0.0)
    skinned.skin_joints, skinned.joint = np.array([0]), None
    posed = skinned.posed(skinned.positions + 1.0, skinned.normals)
    assert not posed.skinned and posed.joint is None and posed.polygons is skinned.polygons
    assert np.array_equal(posed.positions, skinned.positions + 1.0)
    corner = _square("c", 0.0, corner_normals=True)
    moved = corner.posed(corner.positions, corner.corner_normals * -1)
    assert moved.normals is None and np.array_equal(moved.corner_normals, -corner.corner_normals)


# -- one TRS compose/decompose and quaternion order --------------------------------

unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.tuples(unit, unit, unit, unit).filter(lambda q: sum(v * v for v in q) > 0.01),
       st.tuples(st.floats(0.1, 10), st.floats(0.1, 10), st.floats(0.1, 10)),
       st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-100, 100)))
def test_decompose_undoes_compose(q, s, t):
    q = np.array(q) / np.linalg.norm(q)
    q = -q if q[0] < 0 else q                  # decompose gives w >= 0
    m = transforms.compose_trs(np.array(t), q, np.array(s))
    t2, q2, s2 = transforms.decompose_trs(m)
    assert np.allclose(t2, t, atol=1e-9) and np.allclose(s2, s, rtol=1e-9)
    assert np.allclose(q2, q, atol=1e-7) or (abs(q[0]) < 1e-9 and np.allclose(q2, -q, atol=1e-7))
    assert np.allclose(transforms.compose_trs(t2, q2, s2), m, atol=1e-9)


def test_quaternion_order_helpers_are_inverse_and_match_the_files():
    wxyz = np.array([0.5, 0.1, 0.2, 0.3])
    assert transforms.xyzw_from_wxyz(wxyz).tolist() == [0.1, 0.2, 0.3, 0.5]
    assert np.array_equal(transforms.wxyz_from_xyzw(transforms.xyzw_from_wxyz(wxyz)), wxyz)


def test_trs_problems_are_named():
    shear = np.eye(4)
    shear[0, :3] = [1, 1, 0]
    assert transforms.trs_problem(shear) == "shear"
    assert transforms.trs_problem(np.diag([0.0, 1, 1, 1])) == "zero scale"
    assert transforms.trs_problem(np.diag([2.0, 3, 4, 1])) is None
