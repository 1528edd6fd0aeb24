"""Hostile inputs found in the seventh hunt (glTF animation rotations), each
pinned here: fk refuses them in one line, exit 2, naming the file."""

from __future__ import annotations

import pytest

from tests.conftest import validate_gltf
from tests.gltf_builder import Builder
from tests.hostile import assert_refused, run_in_process, snapshot

# -- glTF rotation keys of zero length -------------------------------------------------------------------------


def _rotated(tmp_path, values, interpolation="LINEAR", component=5126, normalized=False, times=(0.0, 1.0)):
    b = Builder()
    root = b.node(name="root")
    arm = b.node(root, name="arm", translation=[1, 0, 0])
    b.node(arm, name="hand", translation=[1, 0, 0])
    b.animate(arm, "rotation", list(times), values, interpolation, component, normalized)
    return b.write_gltf(tmp_path / "zero.gltf")


@pytest.mark.parametrize("values, interpolation, component, normalized", [
    ([[0, 0, 0, 0], [0, 0, 0, 1]], "LINEAR", 5126, False),
    ([[0, 0, 0, 0], [0, 0, 0, 1]], "STEP", 5126, False),
    ([[0, 0, 0, 0], [0, 0, 0, 32767]], "LINEAR", 5122, True),        # a normalized short key of zeros
    ([[0, 0, 0, 0]] * 6, "CUBICSPLINE", 5126, False),
], ids=["linear", "step", "normalized-short", "cubicspline"])
@pytest.mark.parametrize("command", [["pose", "--fps", "10"], ["mesh", "--time", "0.5", "-o", "out.glb"],
                                     ["convert", "-o", "out.usda"]], ids=["pose", "mesh", "convert"])
def test_a_rotation_key_of_zero_length_is_refused(tmp_path, values, interpolation, component, normalized, command):
    """A zero quaternion as an animation key has no rotation: it was an
    internal error (ValueError: quaternion has zero length, exit 3) where a
    node's zero rotation is refused naming the node."""
    path = _rotated(tmp_path, values, interpolation, component, normalized)
    before = snapshot(tmp_path)
    args = [a if a not in ("out.glb", "out.usda") else str(tmp_path / a) for a in command]
    line = assert_refused(run_in_process(args[0], path, *args[1:]), str(path), "animation 0, sampler 0",
                          "rotation key 0", "zero length")
    assert snapshot(tmp_path) == before, line


def test_a_cubicspline_rotation_through_zero_length_is_refused_naming_the_time(tmp_path):
    """Unit keys q and -q with zero tangents: the Hermite curve passes
    through the zero quaternion half way, which no rotation normalises to
    (an internal error, exit 3, before)."""
    values = [[0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, -1], [0, 0, 0, 0]]
    path = _rotated(tmp_path, values, "CUBICSPLINE")
    line = assert_refused(run_in_process("pose", path, "--time", "0.5"), str(path), "arm", "CUBICSPLINE",
                          "zero length", "time 0.5")
    assert "internal" not in line


def test_cubicspline_rotations_near_the_zero_quaternion_still_pose(tmp_path):
    values = [[0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, -1], [0, 0, 0, 0]]
    path = _rotated(tmp_path, values, "CUBICSPLINE")
    outcome = run_in_process("pose", path, "--time", "0.25,0.75,1")
    assert outcome.code == 0, outcome.stderr


# -- data: URIs of a buffer with another media type -----------------------------------------------------------


def _buffer_uri(tmp_path, media: str):
    import base64
    import json

    b = Builder()
    root = b.node(name="root")
    b.animate(root, "translation", [0.0, 1.0], [[0, 0, 0], [1, 0, 0]])
    doc = b._finish(f"data:{media};base64," + base64.b64encode(bytes(b.blob)).decode())
    path = tmp_path / "typed.gltf"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("media", ["image/png", "", "text/plain", "application/octet-stream;charset=x"])
def test_a_buffer_data_uri_of_another_media_type_is_refused(tmp_path, media):
    """glTF 2.0 (3.6.1.1): a buffer's data: URI MUST be
    application/octet-stream or application/gltf-buffer (the validator's
    BUFFER_DATA_URI_MIME_TYPE_INVALID); fk read an image/png one as the
    buffer's bytes."""
    path = _buffer_uri(tmp_path, media)
    line = assert_refused(run_in_process("pose", path, "--fps", "2"), str(path), "buffer 0", "media type")
    assert "application/octet-stream" in line


@pytest.mark.parametrize("media", ["application/octet-stream", "application/gltf-buffer"])
def test_a_buffer_data_uri_of_the_two_media_types_is_read(tmp_path, media):
    outcome = run_in_process("pose", _buffer_uri(tmp_path, media), "--fps", "2")
    assert outcome.code == 0, outcome.stderr


# -- USD animation values beyond the SkelAnimation's float3 translations and half3 scales -----------------------

_HUGE_BVH = ("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation "
             "Yrotation\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333\n"
             "0 0 0 0 0 0\n{x} 0 0 0 0 0\n")


@pytest.mark.parametrize("suffix", ["usda", "usdc"])
def test_a_usd_translation_key_beyond_float3_is_refused_not_written_as_infinity(tmp_path, suffix):
    """A SkelAnimation's translations are float3[]: a BVH root position of
    1e300 was written as inf (exit 0), and fk refused the file it had just
    written ('translations hold non-finite numbers')."""
    path = tmp_path / "huge.bvh"
    path.write_text(_HUGE_BVH.replace("{x}", "1e300"))
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / f"out.{suffix}"), str(path), "'Hips'",
                          "translation", "1e+300", "32-bit")
    assert snapshot(tmp_path) == before, line


def test_a_usd_translation_key_within_float3_is_written(tmp_path):
    path = tmp_path / "big.bvh"
    path.write_text(_HUGE_BVH.replace("{x}", "3e38"))
    assert run_in_process("convert", path, "-o", tmp_path / "out.usda").code == 0
    outcome = run_in_process("pose", tmp_path / "out.usda")
    assert outcome.code == 0, outcome.stderr


def test_a_usd_scale_key_beyond_half3_is_refused_not_written_as_infinity(tmp_path):
    """A SkelAnimation's scales are half3[] (at most 65504): a glTF scale key
    of 1e5 became inf in the written stage."""
    b = Builder()
    root = b.node(name="root")
    b.node(root, name="arm", translation=[1, 0, 0])
    b.animate(root, "scale", [0.0, 1.0], [[1, 1, 1], [1e5, 1, 1]])
    path = b.write_gltf(tmp_path / "scaled.gltf")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.usda", "--fps", "1"), str(path),
                          "'root'", "scale", "half")
    assert snapshot(tmp_path) == before, line


def test_a_rigid_mesh_whose_rest_extent_overflows_float3_is_refused_for_usd(tmp_path):
    """Link geometry on a joint 6e38 from the origin: its rest points in
    world space (the mesh's float3 extent) overflowed to inf, with numpy's
    RuntimeWarning as a second line on stderr, exit 0; fk mesh then refused
    the stage fk had written."""
    import json

    path = tmp_path / "far.json"
    path.write_text(json.dumps({"format": "fk-hierarchy", "version": 1, "name": "far", "joints": [
        {"name": "a", "parent": None, "offset": [3e38, 0, 0], "geometry": [{"shape": "sphere", "radius": 1}]},
        {"name": "b", "parent": "a", "offset": [3e38, 0, 0], "geometry": [{"shape": "sphere", "radius": 1}]}]}))
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.usda"), str(path), "mesh",
                          "32-bit")
    assert snapshot(tmp_path) == before, line


# -- glTF inverse bind matrices that are not affine, or have no inverse -----------------------------------------


def _skinned_with_ibm(tmp_path, ibm):
    import numpy as np

    b = Builder()
    root = b.node(name="root")
    arm = b.node(root, name="arm", translation=[1, 0, 0])
    b.animate(arm, "rotation", [0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]])
    positions = b.accessor([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    joints = b.accessor([[0, 1, 0, 0]] * 3, component=5121)
    weights = b.accessor([[0.5, 0.5, 0, 0]] * 3)
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": positions, "JOINTS_0": joints,
                                                        "WEIGHTS_0": weights}}]}]
    b.doc["skins"] = [{"joints": [root, arm], "inverseBindMatrices": b.accessor(np.asarray(ibm, float))}]
    b.node(name="body", mesh=0, skin=0)
    return b.write_gltf(tmp_path / "ibm.gltf")


def _identities(k: int = 2):
    import numpy as np

    return np.tile(np.eye(4).reshape(1, 16), (k, 1))


@pytest.mark.parametrize("command, out", [("convert", "out.glb"), ("convert", "out.usda"), ("mesh", "out.glb")])
def test_an_inverse_bind_matrix_that_is_not_affine_is_refused(tmp_path, command, out):
    """glTF requires inverse bind matrices to be affine (the validator's
    ACCESSOR_INVALID_IBM): a zero matrix was copied into the glTF fk
    convert wrote (which the validator refused), and fk convert to USD
    ended in an internal error (LinAlgError: Singular matrix, exit 3)."""
    ibm = _identities()
    ibm[1] = 0
    path = _skinned_with_ibm(tmp_path, ibm)
    before = snapshot(tmp_path)
    extra = ["--time", "0.5"] if command == "mesh" else []
    line = assert_refused(run_in_process(command, path, *extra, "-o", tmp_path / out), str(path), "skin 0",
                          "inverseBindMatrices[1]", "not affine")
    assert snapshot(tmp_path) == before, line


def test_a_singular_inverse_bind_matrix_is_refused_for_usd_which_stores_its_inverse(tmp_path):
    """An affine but singular inverse bind matrix (a zero scale) skins in
    glTF, but USD's bindTransforms are its inverse: an internal error
    (LinAlgError, exit 3) before."""
    ibm = _identities()
    ibm[1, 0] = 0                      # the x axis collapsed
    path = _skinned_with_ibm(tmp_path, ibm)
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.usda"), str(path), "'arm'",
                          "singular")
    assert snapshot(tmp_path) == before, line
    outcome = run_in_process("convert", path, "-o", tmp_path / "out.glb")
    assert outcome.code == 0, outcome.stderr
    assert validate_gltf(tmp_path / "out.glb")[0]["numErrors"] == 0


# -- USD skins that glTF cannot hold: weights that do not sum to 1, bind transforms that are not affine ---------


def _usd_case(tmp_path, old: str, new: str):
    from tests.test_hostile_usd import BASE

    assert old in BASE
    path = tmp_path / "case.usda"
    path.write_text(BASE.replace(old, new, 1))
    return path


def test_usd_joint_weights_that_do_not_sum_to_1_are_refused_for_gltf(tmp_path):
    """fk skins USD points with their weights as authored, but glTF requires
    each vertex's to sum to 1: weights [2, 1, 1, 1] were written as they
    are, a glTF the validator refuses (ACCESSOR_WEIGHTS_NON_NORMALIZED)."""
    path = _usd_case(tmp_path, "float[] primvars:skel:jointWeights = [1, 1, 1, 1]",
                     "float[] primvars:skel:jointWeights = [2, 1, 1, 1]")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.glb"), str(path), "vertex 0",
                          "sum to 2", "glTF")
    assert snapshot(tmp_path) == before, line
    outcome = run_in_process("convert", path, "-o", tmp_path / "out.usda")
    assert outcome.code == 0, outcome.stderr


def test_a_usd_bind_transform_that_is_not_affine_is_refused_for_gltf(tmp_path):
    """A bindTransforms matrix whose last column is not (0, 0, 0, 1): its
    inverse was written as an inverse bind matrix the validator refuses
    (ACCESSOR_INVALID_IBM)."""
    path = _usd_case(tmp_path, "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,1,0,1))]\n        rel",
                     "((1,0,0,5),(0,1,0,0),(0,0,1,0),(0,1,0,1))]\n        rel")
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.glb"), str(path), "inverse bind",
                          "not affine")
    assert snapshot(tmp_path) == before, line


def test_a_usd_skin_glTF_can_hold_converts_to_valid_gltf(tmp_path):
    path = _usd_case(tmp_path, "float[] primvars:skel:jointWeights = [1, 1, 1, 1]",
                     "float[] primvars:skel:jointWeights = [1, 1, 1, 1]")
    outcome = run_in_process("convert", path, "-o", tmp_path / "out.glb")
    assert outcome.code == 0, outcome.stderr
    assert validate_gltf(tmp_path / "out.glb")[0]["numErrors"] == 0


@pytest.mark.parametrize("weights", ["[1.000004, 0.999996, 1, 1]", "[0.996, 1.004, 0.992, 1]"])
def test_usd_joint_weights_a_rounding_from_1_are_rescaled_into_valid_gltf(tmp_path, weights):
    # (float drift, and what 8-bit weights are often off by: a few 255ths)
    path = _usd_case(tmp_path, "float[] primvars:skel:jointWeights = [1, 1, 1, 1]",
                     f"float[] primvars:skel:jointWeights = {weights}")
    outcome = run_in_process("convert", path, "-o", tmp_path / "out.glb")
    assert outcome.code == 0, outcome.stderr
    assert validate_gltf(tmp_path / "out.glb")[0]["numErrors"] == 0


def test_usd_joint_weights_further_from_1_than_rounding_are_refused_for_gltf(tmp_path):
    path = _usd_case(tmp_path, "float[] primvars:skel:jointWeights = [1, 1, 1, 1]",
                     "float[] primvars:skel:jointWeights = [0.98, 1, 1, 1]")
    assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.glb"), str(path), "vertex 0",
                   "sum to 0.98", "glTF")


# -- bones drawn for a BVH whose offsets overflow ----------------------------------------------------------------

def test_a_bone_whose_length_overflows_is_refused_in_one_line(tmp_path):
    """fk mesh on a BVH with an OFFSET of 1e300: numpy's RuntimeWarnings
    (overflow in dot, invalid value in multiply and matmul) came before
    fk's error, four lines on stderr for one."""
    path = tmp_path / "far.bvh"
    path.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
                    "  JOINT Leg\n  {\n    OFFSET 0 1e300 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
                    "    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n}\nMOTION\nFrames: 1\n"
                    "Frame Time: 0.0333\n0 0 0 0 0 0\n")
    before = snapshot(tmp_path)
    assert_refused(run_in_process("mesh", path, "-o", tmp_path / "out.glb"), str(path), "'Hips->Leg'",
                   "not finite")
    assert snapshot(tmp_path) == before


# -- plot strokes that run far off the canvas ---------------------------------------------------------------------

def test_a_capsule_running_far_off_the_canvas_is_walked_over_the_canvas_only():
    """A bone 2.9e18 pixels long (a BVH root OFFSET of -1e30 and a bone of
    1e16 made fk plot's view so): its columns were walked all along, an
    internal error (ValueError: array is too big, exit 3) once they passed
    what numpy can allocate. Pixels off the canvas are never drawn: the
    walk now covers the canvas only, pixel for pixel as before."""
    import numpy as np

    from fkcore.raster import strokes

    size = (64, 48)
    for near_a, near_b, far_a, far_b in [((-3.0, 10.3), (67.0, 10.3), (-1e18, 10.3), (1e18, 10.3)),
                                         ((30.2, -3.0), (30.2, 51.0), (30.2, -1e18), (30.2, 1e18)),
                                         ((-3.0, -3.0), (51.0, 51.0), (-1e5, -1e5), (1e5, 1e5))]:
        near = strokes.capsule_pixels(np.array([near_a]), np.array([near_b]), np.array([2.4]), size)
        far = strokes.capsule_pixels(np.array([far_a]), np.array([far_b]), np.array([2.4]), size)
        drawn = sorted(set(near[0][0][near[0][1] > 0].tolist()))
        assert drawn and drawn == sorted(set(far[0][0][far[0][1] > 0].tolist()))
    spent = []                         # (a diagonal 1e18 long: where it crosses is lost to rounding, but cheap)
    strokes.capsule_pixels(np.array([[-1e18, -1e18]]), np.array([[1e18, 1e18]]), np.array([2.4]), size,
                           spend=spent.append)
    assert 0 < spent[0] < 10_000


def test_a_plot_whose_view_makes_a_bone_of_1e18_pixels_is_not_an_internal_error(tmp_path):
    """The shipped BVH sample with its root OFFSET made -1e30 and one bone
    1e16 long: fk plot was an internal error (exit 3)."""
    from tests.conftest import ROOT

    lines = (ROOT / "samples" / "bvh" / "bvhio_example" / "example.bvh").read_text().split("\n")
    assert lines[4].split() == ["OFFSET", "0.00", "0.00", "0.00"] and lines[40].split()[2] == "-9.93"
    lines[4], lines[40] = "\tOFFSET\t0.00\t-1e30\t0.00", "\t\t\t\t\t\tOFFSET\t 0.00\t1e16\t 0.00"
    path = tmp_path / "far.bvh"
    path.write_text("\n".join(lines))
    outcome = run_in_process("plot", path, "-o", tmp_path / "out.png")
    assert outcome.code in (0, 2) and len(outcome.error_lines) <= 1, outcome.stderr


# -- glTF key times that 32-bit floats cannot keep apart ----------------------------------------------------------

def test_key_times_that_round_to_one_float_are_refused_for_gltf(tmp_path):
    """A BVH of Frame Time 1e-300: frame 1 at 1e-300 s is 0 as a 32-bit
    float, so fk convert wrote key times 0, 0, a glTF the validator refuses
    (ACCESSOR_ANIMATION_INPUT_NON_INCREASING)."""
    path = tmp_path / "fast.bvh"
    path.write_text(_HUGE_BVH.replace("{x}", "1").replace("Frame Time: 0.0333", "Frame Time: 1e-300"))
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("convert", path, "-o", tmp_path / "out.glb"), str(path), "key times",
                          "32-bit")
    assert snapshot(tmp_path) == before, line
    assert run_in_process("convert", path, "-o", tmp_path / "out.usda").code == 0
