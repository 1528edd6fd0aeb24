"""Findings of a hostile-input hunt against the USD reader after several
Skeletons per stage and lazy sample reading came in, one test (or a few)
each; each failed before its fix. Every stage is built here, in a temporary
folder, and checked against UsdSkel's own queries where there is an answer
to compare.

The promises held to (README, "What fk promises"): what fk computes is what
UsdSkel computes on the same stage; bad input is exit 2 with one ``fk:
error: FILE: problem`` line, never exit 3, no traceback.
"""

from __future__ import annotations

import numpy as np
import pytest

from tests.hostile import assert_refused, run_in_process

IDENTITY = "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))"
BINDING_API = '(prepend apiSchemas = ["SkelBindingAPI"])'


def _moved(x: float) -> str:
    return f"((1,0,0,0),(0,1,0,0),(0,0,1,0),({x},0,0,1))"


def _skeleton(name: str, joints: list, *lines: str, api: bool = True) -> str:
    """A Skeleton prim whose joint k sits k + 1 along x from its parent."""
    mats = ", ".join(_moved(k + 1) for k in range(len(joints)))
    body = "\n".join([f"uniform token[] joints = [{', '.join(map(repr, joints))}]".replace("'", '"'),
                      f"uniform matrix4d[] bindTransforms = [{mats}]",
                      f"uniform matrix4d[] restTransforms = [{mats}]", *lines])
    return f'def Skeleton "{name}" {BINDING_API if api else ""}\n{{\n{body}\n}}\n'


def _animation(name: str, joints: list) -> str:
    """A SkelAnimation of every channel (UsdSkel poses no other), moving the
    joints' translations from (0, 5, 0) at time 0 to (0, 9, 0) at time 10."""
    n = len(joints)
    listed = ", ".join(f'"{j}"' for j in joints)
    return f"""def SkelAnimation "{name}"
{{
uniform token[] joints = [{listed}]
float3[] translations.timeSamples = {{ 0: [{', '.join(['(0,5,0)'] * n)}], 10: [{', '.join(['(0,9,0)'] * n)}] }}
quatf[] rotations = [{', '.join(['(1,0,0,0)'] * n)}]
half3[] scales = [{', '.join(['(1,1,1)'] * n)}]
}}
"""


def _prim(kind: str, name: str, *children: str, api: bool = False) -> str:
    return f'def {kind} "{name}" {BINDING_API if api else ""}\n{{\n' + "\n".join(children) + "\n}\n"


def _stage(path, *prims: str):
    path.write_text("#usda 1.0\n" + "\n".join(prims))
    return path


def _usdskel_positions(path, skel_path: str, t: float) -> np.ndarray:
    """UsdSkel's ComputeJointWorldTransforms at ``t`` (every SkelRoot populated): (J, 3)."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    for prim in stage.Traverse():
        if prim.IsA(UsdSkel.Root):
            cache.Populate(UsdSkel.Root(prim), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath(skel_path)))
    return np.array(query.ComputeJointWorldTransforms(UsdGeom.XformCache(t), False))[:, 3, :3]


def _fk_positions(outcome) -> np.ndarray:
    lines = outcome.stdout.decode().splitlines()
    header = lines[0].split(",")
    x = header.index("x")
    return np.array([[float(v) for v in line.split(",")[x:x + 3]] for line in lines[1:]])


# -- 1: an animationSource UsdSkel stops at is passed over -------------------------------
# formats/usd/reader.py::_animation_source walks up from the Skeleton to the
# first prim whose skel:animationSource targets a SkelAnimation. UsdSkel
# stops at the first prim with SkelBindingAPI that authors the relationship:
# a target that is not a SkelAnimation, or an empty target list (authored to
# block what an ancestor binds), leaves the skeleton at rest. fk posed the
# ancestor's animation instead: joint positions silently not UsdSkel's.

@pytest.mark.parametrize("own", ["rel skel:animationSource = </Root/NotAnAnimation>",
                                 "rel skel:animationSource = None"])
def test_an_animation_source_usdskel_stops_at_is_not_passed_over(tmp_path, own):
    joints = ["a", "a/b"]
    source = _stage(tmp_path / "blocked.usda", _prim(
        "SkelRoot", "Root", "rel skel:animationSource = </Root/Anim>",
        _skeleton("Skel", joints, own), 'def Xform "NotAnAnimation"\n{\n}', _animation("Anim", joints), api=True))
    outcome = run_in_process("pose", source, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    np.testing.assert_allclose(_fk_positions(outcome), _usdskel_positions(source, "/Root/Skel", 5.0), atol=1e-9)
    if "NotAnAnimation" in own:       # said, as UsdSkel says it
        assert "/Root/NotAnAnimation" in outcome.stderr.decode() and "rest" in outcome.stderr.decode()


def test_an_animation_source_without_binding_api_is_still_passed_over_as_usdskel_does(tmp_path):
    """UsdSkel ignores the relationship on a prim without SkelBindingAPI: the
    ancestor's animation poses the skeleton, in fk too."""
    joints = ["a", "a/b"]
    source = _stage(tmp_path / "inherited.usda", _prim(
        "SkelRoot", "Root", "rel skel:animationSource = </Root/Anim>",
        _skeleton("Skel", joints, "rel skel:animationSource = </Root/NotAnAnimation>", api=False),
        'def Xform "NotAnAnimation"\n{\n}', _animation("Anim", joints), api=True))
    outcome = run_in_process("pose", source, "--time", "5", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    np.testing.assert_allclose(_fk_positions(outcome), _usdskel_positions(source, "/Root/Skel", 5.0), atol=1e-6)


# -- 2: fk info --skeleton: a broken skeleton it did not pick is an internal error ------
# formats/usd/reader.py::describe counts every Skeleton's joints, and every
# skinned mesh's points and blend shapes, with len(attr.Get() or []): an
# ``int joints = 5`` on a skeleton --skeleton leaves out (never checked) is
# TypeError, exit 3; a single token where token[] belongs counted its letters.

def test_info_describes_what_it_did_not_read_without_an_internal_error(tmp_path):
    mesh = _prim("Mesh", "M", "float points = 3", "int[] faceVertexCounts = [3]", "int[] faceVertexIndices = [0, 0, 0]",
                 "rel skel:skeleton = </Root/Skel>", 'uniform token skel:blendShapes = "smile"', api=True)
    source = _stage(tmp_path / "broken_other.usda", _prim(
        "SkelRoot", "Root", _skeleton("Skel", ["a", "a/b"]), 'def Skeleton "Broken"\n{\nint joints = 5\n}', mesh))
    outcome = run_in_process("info", source, "--skeleton", "/Root/Skel", "--format", "json", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    import json

    info = json.loads(outcome.stdout)
    found = {s["path"]: s for s in info["skeletons"]}
    assert found["/Root/Skel"]["joints"] == 2 and found["/Root/Broken"]["joints"] == 0
    assert info["skinned_meshes"][0]["points"] == 0 and info["skinned_meshes"][0]["blend_shapes"] == 0


# -- 3: a skeleton moved by one time sample is posed where its default value puts it --
# formats/usd/reader.py::_to_world_sampler asks TransformMightBeTimeVarying,
# which is False for one time sample (the value is the same at every time);
# fk then used the transform at the default time, but USD resolves a time
# sample over the default at every time: every joint off by the difference.

@pytest.mark.parametrize("where", ["skeleton", "ancestor"])
def test_a_transform_of_one_time_sample_wins_over_its_default(tmp_path, where):
    joints = ["a", "a/b"]
    moved = ['double3 xformOp:translate = (0, 0, 0)', 'double3 xformOp:translate.timeSamples = { 3: (5, 6, 7) }',
             'uniform token[] xformOpOrder = ["xformOp:translate"]']
    own = moved if where == "skeleton" else []
    around = moved if where == "ancestor" else []
    source = _stage(tmp_path / "one_sample.usda", _prim("Xform", "World", *around, _prim(
        "SkelRoot", "Root", _skeleton("Skel", joints, "rel skel:animationSource = </World/Root/Anim>", *own),
        _animation("Anim", joints))))
    for time in ("5", "0,10"):
        outcome = run_in_process("pose", source, "--time", time, cwd=tmp_path)
        assert outcome.code == 0, outcome.stderr.decode()
        theirs = np.concatenate([_usdskel_positions(source, "/World/Root/Skel", float(t)) for t in time.split(",")])
        np.testing.assert_allclose(_fk_positions(outcome), theirs, atol=1e-6)


def test_a_transform_not_finite_at_a_late_time_is_named_with_that_time(tmp_path):
    """(with 3) the message named joint 'a' and 'frame 0', not the transform."""
    joints = ["a", "a/b"]
    moved = ['double3 xformOp:translate.timeSamples = { 0: (0, 0, 0), 10: (nan, 0, 0) }',
             'uniform token[] xformOpOrder = ["xformOp:translate"]']
    source = _stage(tmp_path / "late_nan.usda", _prim("SkelRoot", "Root", _skeleton(
        "Skel", joints, "rel skel:animationSource = </Root/Anim>", *moved), _animation("Anim", joints)))
    line = assert_refused(run_in_process("pose", source, "--time", "0,10", cwd=tmp_path), "late_nan.usda")
    assert "skeleton /Root/Skel" in line and "not finite at time 10" in line, line


# -- 4: Skeletons and meshes inside instances are left out without a word --------------
# formats/usd/reader.py::_choose_skeletons and meshes.py::_mesh_parts walk
# stage.Traverse(), which skips instance proxies: of a crowd of instanced
# characters fk posed none (or only the prototype's own prim when it is one
# on the stage), though --skeleton reaches them and UsdSkel poses them all.

def _crowd(tmp_path):
    joints = ["a", "a/b"]
    character = _prim("SkelRoot", "Character", _skeleton("Skel", joints, "rel skel:animationSource = </Character/Anim>"),
                      _animation("Anim", joints), _prim(
                          "Mesh", "Body", "point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]",
                          "int[] faceVertexCounts = [3]", "int[] faceVertexIndices = [0, 1, 2]",
                          "rel skel:skeleton = </Character/Skel>",
                          'int[] primvars:skel:jointIndices = [1, 1, 1] (interpolation = "vertex"\nelementSize = 1)',
                          'float[] primvars:skel:jointWeights = [1, 1, 1] (interpolation = "vertex"\nelementSize = 1)',
                          api=True))
    instances = [f'def SkelRoot "{name}" (instanceable = true\nreferences = </Character>)\n{{\n'
                 f'double3 xformOp:translate = ({x}, 0, 0)\nuniform token[] xformOpOrder = ["xformOp:translate"]\n}}\n'
                 for name, x in (("One", 10), ("Two", 20))]
    return _stage(tmp_path / "crowd.usda", 'class "Prototypes"\n{\n}\n',
                  character.replace('def SkelRoot "Character"', 'class SkelRoot "Character"'), *instances)


def test_skeletons_inside_instances_are_posed_as_usdskel_poses_them(tmp_path):
    from pxr import Usd, UsdGeom, UsdSkel

    source = _crowd(tmp_path)
    outcome = run_in_process("pose", source, "--time", "5", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    stage = Usd.Stage.Open(str(source))
    cache = UsdSkel.Cache()
    theirs = []
    for path in ("/One/Skel", "/Two/Skel"):
        cache.Populate(UsdSkel.Root(stage.GetPrimAtPath(path).GetParent()), Usd.TraverseInstanceProxies())
        # (instances share their prototype's SkeletonQuery: its skeleton
        # space, which the instance's own world transform places)
        prim = stage.GetPrimAtPath(path)
        in_skel = np.array(cache.GetSkelQuery(UsdSkel.Skeleton(prim)).ComputeJointSkelTransforms(5.0))
        theirs.append((in_skel @ np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(5.0)))[:, 3, :3])
    np.testing.assert_allclose(_fk_positions(outcome), np.concatenate(theirs), atol=1e-6)
    assert b"/One/Skel:a/b" in outcome.stdout and b"/Two/Skel:a/b" in outcome.stdout


def test_meshes_inside_instances_are_posed(tmp_path):
    from pxr import Usd, UsdGeom

    source = _crowd(tmp_path)
    out = tmp_path / "posed.usda"
    outcome = run_in_process("mesh", source, "--time", "5", "-o", out, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    written = Usd.Stage.Open(str(out))
    meshes = {str(p.GetPath()): np.array(UsdGeom.Mesh(p).GetPointsAttr().Get())
              for p in written.Traverse() if p.IsA(UsdGeom.Mesh)}
    assert len(meshes) == 2, list(meshes)
    # every point rides joint a/b, bound at (2, 0, 0), at (0, 14, 0) at time 5, plus the instance's offset
    for (_, points), x in zip(sorted(meshes.items()), (10, 20)):
        np.testing.assert_allclose(points, np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]) + [x - 2, 14, 0], atol=1e-5)


# -- 5: an animation of joints the skeleton lacks is refused; UsdSkel poses it ----------
# formats/usd/reader.py::_animation_tracks refused a SkelAnimation naming a
# joint not in the skeleton ("joint 'a/z' is not in the skeleton", exit 2).
# UsdSkel maps the joints the two share and ignores the others (one
# animation may drive skeletons of different joint sets: a crowd's levels
# of detail); fk refused the whole stage.

def test_animation_joints_the_skeleton_lacks_are_ignored_as_usdskel_ignores_them(tmp_path):
    animated = ["a", "a/z", "a/b"]
    source = _stage(tmp_path / "extra_joint.usda", _prim(
        "SkelRoot", "Root",
        _skeleton("Small", ["a", "a/b"], "rel skel:animationSource = </Root/Anim>"),
        _skeleton("Large", ["a", "a/b", "a/z"], "rel skel:animationSource = </Root/Anim>"),
        _animation("Anim", animated)))
    outcome = run_in_process("pose", source, "--time", "5", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    theirs = np.concatenate([_usdskel_positions(source, path, 5.0) for path in ("/Root/Small", "/Root/Large")])
    np.testing.assert_allclose(_fk_positions(outcome), theirs, atol=1e-6)
    warning = outcome.stderr.decode()
    assert "'a/z'" in warning and "/Root/Small" in warning and "ignored" in warning, warning


# -- 6: a mesh's points authored as time samples are "missing", or silently at rest ---
# formats/usd/meshes.py::_mesh_parts read points with Get() (the default
# time): points authored as time samples alone were refused as "points are
# missing"; beside a default value, the samples (what USD resolves at every
# time, and what UsdSkel skins) were silently passed over for it.

def _skinned_triangle(points: str) -> str:
    return _prim("Mesh", "Body", points, "int[] faceVertexCounts = [3]", "int[] faceVertexIndices = [0, 1, 2]",
                 "rel skel:skeleton = </Root/Skel>",
                 'int[] primvars:skel:jointIndices = [1, 1, 1] (interpolation = "vertex"\nelementSize = 1)',
                 'float[] primvars:skel:jointWeights = [1, 1, 1] (interpolation = "vertex"\nelementSize = 1)', api=True)


@pytest.mark.parametrize("with_default", [False, True])
def test_points_of_one_time_sample_are_skinned_as_usdskel_skins_them(tmp_path, with_default):
    from pxr import Usd, UsdGeom

    from tests.test_usd_several_skeletons import usdskel_points

    joints = ["a", "a/b"]
    points = ["point3f[] points.timeSamples = { 2: [(0, 0, 3), (1, 0, 3), (0, 1, 3)] }"]
    if with_default:
        points.append("point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]")
    source = _stage(tmp_path / "sampled_points.usda", _prim(
        "SkelRoot", "Root", _skeleton("Skel", joints, "rel skel:animationSource = </Root/Anim>"),
        _animation("Anim", joints), _skinned_triangle("\n".join(points))))
    out = tmp_path / "posed.usda"
    outcome = run_in_process("mesh", source, "--time", "5", "-o", out, cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    written = Usd.Stage.Open(str(out))
    ours = np.array(UsdGeom.Mesh(written.GetPrimAtPath("/Root/Body")).GetPointsAttr().Get())
    np.testing.assert_allclose(ours, usdskel_points(source, "/Root/Body", "/Root/Skel", 5.0), atol=1e-5)


def test_animated_points_are_said_to_be_posed_as_at_one_time(tmp_path):
    joints = ["a", "a/b"]
    points = "point3f[] points.timeSamples = { 0: [(0, 0, 0), (1, 0, 0), (0, 1, 0)], 10: [(0, 0, 3), (1, 0, 3), (0, 1, 3)] }"
    source = _stage(tmp_path / "animated_points.usda", _prim(
        "SkelRoot", "Root", _skeleton("Skel", joints, "rel skel:animationSource = </Root/Anim>"),
        _animation("Anim", joints), _skinned_triangle(points)))
    outcome = run_in_process("mesh", source, "--time", "5", "-o", tmp_path / "posed.usda", cwd=tmp_path)
    assert outcome.code == 0, outcome.stderr.decode()
    said = outcome.stderr.decode()
    assert "/Root/Body" in said and "animated" in said and "time 0" in said, said


# -- 7: a stage of many characters takes time quadratic in their number ----------------
# formats/usd/state.py::UsdState.skeleton_of scanned every skeleton read,
# comparing prims, for each skinned mesh (fk mesh, fk plot --mesh) and each
# Skeleton (fk info): 4,000 one-joint characters took 5 s in fk info, 40,000
# (a 10 MB text file) minutes. (Counted, not timed: prims compared per look-up.)

def test_finding_the_skeleton_of_a_prim_compares_no_prims():
    from fkcore.formats.usd.state import UsdSkeleton, UsdState

    compared = []

    class Prim:
        def __init__(self, path):
            self.path = path

        def GetPath(self):
            return self.path

        def __eq__(self, other):
            compared.append(1)
            return self.path == other.path

        __hash__ = None

    prims = [Prim(f"/C{k}/Skel") for k in range(500)]
    skeletons = [UsdSkeleton(prim=p, joints=["a"], first=k, bind=None, skel_to_world=np.eye(4))
                 for k, p in enumerate(prims)]
    state = UsdState(stage=None, skeletons=skeletons, time_codes_per_second=24.0)
    assert [state.skeleton_of(Prim(p.path)) for p in prims] == list(range(500))
    assert state.skeleton_of(Prim("/Elsewhere")) is None
    assert len(compared) <= 2 * len(prims), len(compared)


# -- 8: time codes at the ends of the float range: an internal error, or an unclear one -
# formats/usd/reader.py::_time_code_range counted the frames of start
# -1e308 to end 1e308 with math.floor(inf): OverflowError, exit 3. Time
# samples at -1e308 and 1e308 are finite, but the span between them is not:
# interpolating between them gave NaN, refused as "joint 'a': its world
# position is not finite", blaming the joint.

def test_a_time_code_range_wider_than_a_float_is_refused_not_an_internal_error(tmp_path):
    joints = ["a", "a/b"]
    source = tmp_path / "wide_range.usda"
    source.write_text("#usda 1.0\n(\nstartTimeCode = -1e308\nendTimeCode = 1e308\n)\n" + _prim(
        "SkelRoot", "Root", _skeleton("Skel", joints, "rel skel:animationSource = </Root/Anim>"),
        _animation("Anim", joints)))
    line = assert_refused(run_in_process("pose", source, cwd=tmp_path), "wide_range.usda")
    assert "time codes" in line and "--max-frames" in line, line


def test_time_samples_whose_span_is_not_a_number_are_refused_naming_them(tmp_path):
    joints = ["a", "a/b"]
    animation = _animation("Anim", joints).replace("{ 0: ", "{ -1e308: ").replace(", 10: ", ", 1e308: ")
    source = _stage(tmp_path / "wide_samples.usda", _prim(
        "SkelRoot", "Root", _skeleton("Skel", joints, "rel skel:animationSource = </Root/Anim>"), animation))
    line = assert_refused(run_in_process("pose", source, cwd=tmp_path), "wide_samples.usda")
    assert "/Root/Anim: translations" in line and "-1e+308" in line, line


# -- 9: a layer offset that maps time samples onto one time ---------------------------
# A sublayer offset of 1e300 maps samples at 0, 1, 2... all to 1e300 (the
# float cannot tell them apart); GetTimeSamples then lists one time many
# times, and interpolating between them divided by zero: refused as "joint
# 'a': its world position is not finite", blaming the joint, not the offset.

def test_time_samples_a_layer_offset_maps_onto_one_time_are_refused_naming_them(tmp_path):
    from pxr import Sdf

    joints = ["a", "a/b"]
    _stage(tmp_path / "inner.usda", _prim(
        "SkelRoot", "Root", _skeleton("Skel", joints, "rel skel:animationSource = </Root/Anim>"),
        _animation("Anim", joints)))
    layer = Sdf.Layer.CreateNew(str(tmp_path / "far.usda"))
    layer.subLayerPaths.append("inner.usda")
    layer.subLayerOffsets[0] = Sdf.LayerOffset(1e300, 1.0)
    layer.Save()
    line = assert_refused(run_in_process("pose", tmp_path / "far.usda", cwd=tmp_path), "far.usda")
    assert "/Root/Anim: translations" in line and "one time" in line and "1e+300" in line, line
