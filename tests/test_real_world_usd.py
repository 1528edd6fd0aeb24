"""USD stages as real tools write them (issue 16): a Skeleton that names its
animation by ``skel:animationSource`` without SkelBindingAPI applied.

UsdSkel ignores such a binding (the rest pose); fk poses the animation the
file names, warns on stderr naming the prim, and follows UsdSkel with
``--usdskel-bindings``. UsdSkel's own SkeletonQuery is the oracle."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import run_fk, table_positions

I4 = "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1))"
UP1 = "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))"


def stage_text(skel_api: bool, root_binding: bool = False, root_api: bool = False) -> str:
    skel_schemas = '(\n        prepend apiSchemas = ["SkelBindingAPI"]\n    )' if skel_api else ""
    root_schemas = '(\n    prepend apiSchemas = ["SkelBindingAPI"]\n)' if root_api else ""
    skel_rel = "" if root_binding else "        rel skel:animationSource = </Root/Anim>\n"
    root_rel = "    rel skel:animationSource = </Root/Anim>\n" if root_binding else ""
    return f'''#usda 1.0
(
    startTimeCode = 0
    endTimeCode = 10
)

def SkelRoot "Root" {root_schemas}
{{
{root_rel}    def Skeleton "Skel" {skel_schemas}
    {{
        uniform token[] joints = ["A", "A/B"]
        uniform matrix4d[] restTransforms = [{I4}, {UP1}]
        uniform matrix4d[] bindTransforms = [{I4}, {UP1}]
{skel_rel}    }}

    def SkelAnimation "Anim"
    {{
        uniform token[] joints = ["A", "A/B"]
        float3[] translations.timeSamples = {{
            0: [(0, 0, 0), (0, 1, 0)],
            10: [(2, 0, 0), (0, 1, 0)],
        }}
        quatf[] rotations.timeSamples = {{
            0: [(1, 0, 0, 0), (1, 0, 0, 0)],
            10: [(0.7071068, 0, 0, 0.7071068), (1, 0, 0, 0)],
        }}
        half3[] scales = [(1, 1, 1), (1, 1, 1)]
    }}
}}
'''


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def usdskel_positions(path, times) -> np.ndarray:
    """Joint world positions by UsdSkel's SkeletonQuery, frame after frame."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/Root")), Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Root/Skel")))
    out = []
    for t in times:
        worlds = query.ComputeJointWorldTransforms(UsdGeom.XformCache(t))
        out.extend([list(m.ExtractTranslation()) for m in worlds])
    return np.array(out)


TIMES = ["--time", "0,2.5,10"]


def test_unbound_animation_is_posed_with_a_warning(tmp_path):
    bound = write(tmp_path, "bound.usda", stage_text(skel_api=True))
    unbound = write(tmp_path, "unbound.usda", stage_text(skel_api=False))
    r_bound = run_fk("pose", bound, *TIMES)
    r = run_fk("pose", unbound, *TIMES)
    assert r_bound.returncode == 0 and r_bound.stderr == b""
    assert r.returncode == 0, r.stderr.decode()
    lines = r.stderr.decode().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"fk: warning: {unbound}: /Root/Skel ")
    assert "/Root/Anim" in lines[0] and "SkelBindingAPI" in lines[0] and "--usdskel-bindings" in lines[0]
    # posed from the animation: what UsdSkel gives once the API is applied
    np.testing.assert_allclose(table_positions(r.stdout)[1], usdskel_positions(bound, [0, 2.5, 10]), atol=1e-6)
    assert table_positions(r.stdout)[1].tolist() == table_positions(r_bound.stdout)[1].tolist()


def test_usdskel_bindings_does_as_usdskel(tmp_path):
    unbound = write(tmp_path, "unbound.usda", stage_text(skel_api=False))
    r = run_fk("pose", unbound, "--usdskel-bindings")
    assert r.returncode == 0 and r.stderr == b"", r.stderr.decode()
    np.testing.assert_allclose(table_positions(r.stdout)[1], usdskel_positions(unbound, [5.0]), atol=1e-9)
    # no animation then: asking for times is refused as for any stage without one
    r = run_fk("pose", unbound, "--usdskel-bindings", *TIMES)
    assert r.returncode == 2 and b"has no animation" in r.stderr


@pytest.mark.parametrize("root_api", [False, True])
def test_binding_on_an_ancestor(tmp_path, root_api):
    path = write(tmp_path, "s.usda", stage_text(skel_api=True, root_binding=True, root_api=root_api))
    r = run_fk("pose", path, *TIMES)
    assert r.returncode == 0, r.stderr.decode()
    if root_api:
        assert r.stderr == b""
        np.testing.assert_allclose(table_positions(r.stdout)[1], usdskel_positions(path, [0, 2.5, 10]), atol=1e-6)
    else:
        line, = r.stderr.decode().splitlines()
        assert line.startswith(f"fk: warning: {path}: /Root names the animation /Root/Anim")
        strict = run_fk("pose", path, "--usdskel-bindings")
        assert strict.returncode == 0 and strict.stderr == b""
        np.testing.assert_allclose(table_positions(strict.stdout)[1], usdskel_positions(path, [0]), atol=1e-9)


def test_info_and_mesh_follow_the_same_choice(tmp_path):
    unbound = write(tmp_path, "unbound.usda", stage_text(skel_api=False))
    r = run_fk("info", unbound)
    assert r.returncode == 0 and b"/Root/Anim" in r.stdout and r.stderr.count(b"fk: warning:") == 1
    r = run_fk("info", unbound, "--usdskel-bindings")
    assert r.returncode == 0 and b"/Root/Anim" not in r.stdout and r.stderr == b""


def test_a_broken_unbound_animation_is_one_error_line(tmp_path):
    text = stage_text(skel_api=False).replace("10: [(2, 0, 0), (0, 1, 0)]", "10: [(2, 0, 0)]")
    path = write(tmp_path, "bad.usda", text)
    r = run_fk("pose", path)
    assert r.returncode == 2
    line, = r.stderr.decode().splitlines()
    assert line.startswith(f"fk: error: {path}: ")
