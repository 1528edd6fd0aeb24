"""The JSON hierarchy format: every key as documented, every error named."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import fkcore
from fkcore.errors import InputError
from fkcore.formats import json as json_hierarchy
from fkcore.formats.json import parse
from tests import reference as ref

ISSUE_EXAMPLE = {"joints": [
    {"name": "root", "parent": None, "offset": [0, 0, 0], "rotate": "x"},
    {"name": "j1", "parent": "root", "offset": [0, 0, 1], "rotate": "ypr"},
    {"name": "tip", "parent": "j1", "offset": [0, 0, 1]},
]}


def pose(doc, values):
    skeleton = parse(doc).skeleton
    return fkcore.forward(skeleton, fkcore.Poses(np.atleast_2d(np.asarray(values, dtype=float)))), skeleton


def test_the_documented_example_loads_and_poses():
    skeleton = parse(ISSUE_EXAMPLE).skeleton
    assert skeleton.names == ("root", "j1", "tip")
    assert skeleton.parents.tolist() == [-1, 0, 1]
    assert skeleton.n_values == 4 and skeleton.end_effectors() == (2,)
    root, yaw, pitch, roll = np.radians([90, 30, 45, 0])
    world, _ = pose(ISSUE_EXAMPLE, [root, yaw, pitch, roll])
    expected = ref.t(0, 0, 1) @ ref.rz(roll) @ ref.rx(pitch) @ ref.ry(yaw) @ ref.t(0, 0, 1) @ ref.rx(root)
    np.testing.assert_allclose(world[0, 2], expected, atol=1e-12)


def one_joint(**keys):
    return {"joints": [{"name": "a", **keys}]}


def test_ypr_equals_zxy_with_values_reordered():
    y, p, r = 0.3, -1.1, 0.8
    a, _ = pose(one_joint(rotate="ypr"), [y, p, r])
    b, _ = pose(one_joint(rotate="zxy"), [r, p, y])
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_axis_list_is_normalised_and_single_axis_letters_match():
    a, _ = pose(one_joint(rotate=[0, 3, 0]), [0.7])
    b, _ = pose(one_joint(rotate="y"), [0.7])
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_prismatic_and_free_translation_follow_rotation():
    world, sk = pose(one_joint(translate=[0, 0, 2]), [1.5])           # T(l, v0)
    np.testing.assert_allclose(world[0, 0, 3, :3], [0, 0, 1.5], atol=1e-12)
    world, sk = pose(one_joint(rotate="x", translate="xyz", offset=[1, 0, 0]), [math.pi / 2, 0, 1, 0])
    # values: rotation first, then translation; motion R(values) @ T(values)
    assert [c for c in sk.value_labels()] == ["a.0", "a.1", "a.2", "a.3"]
    np.testing.assert_allclose(world[0, 0], ref.rx(math.pi / 2) @ ref.t(0, 1, 0) @ ref.t(1, 0, 0), atol=1e-12)


def test_rest_rotation_makes_angles_turn_about_rest_oriented_axes():
    doc = {"joints": [{"name": "a", "rest_rotation": [90, 0, 0], "rotate": "x"},
                      {"name": "b", "parent": "a", "offset": [0, 0, 1]}]}
    world, _ = pose(doc, [math.radians(30)])
    expected = ref.t(0, 0, 1) @ ref.rx(math.radians(30)) @ ref.ry(math.radians(90))
    np.testing.assert_allclose(world[0, 1], expected, atol=1e-12)
    quat = {"joints": [{"name": "a", "rest_rotation": [math.cos(math.pi / 4), 0, math.sin(math.pi / 4), 0],
                        "rotate": "x"}, {"name": "b", "parent": "a", "offset": [0, 0, 1]}]}
    world_q, _ = pose(quat, [math.radians(30)])
    np.testing.assert_allclose(world_q, world, atol=1e-12)


def test_limits_are_in_the_hierarchy_angle_unit():
    sk = parse(one_joint(rotate="x", limits=[[-90, 45]])).skeleton
    np.testing.assert_allclose(sk.limits, [[-math.pi / 2, math.pi / 4]])
    sk = parse({"angle_unit": "rad", "joints": [{"name": "a", "rotate": "x", "limits": [[-1, 1]]}]}).skeleton
    np.testing.assert_allclose(sk.limits, [[-1, 1]])


def test_several_roots_and_any_order():
    doc = {"joints": [{"name": "c", "parent": "b"}, {"name": "b", "parent": "a"}, {"name": "a"},
                      {"name": "other", "rotate": "z"}]}
    sk = parse(doc).skeleton
    assert sk.names == ("a", "b", "c", "other")
    assert sk.roots == (0, 3)


@pytest.mark.parametrize("doc, message", [
    ({"joints": [{"name": "a"}, {"name": "a"}]}, "joint 'a': duplicate name"),
    ({"joints": [{"name": "root"}, {"name": "b", "parent": "rot"}]}, "unknown parent 'rot' (did you mean 'root'?)"),
    ({"joints": [{"name": "a", "parent": "b"}, {"name": "b", "parent": "a"}]}, "cycle: a -> b -> a"),
    ({"joints": [{"name": "a", "parent": "a"}]}, "joint 'a': is its own parent"),
    ({"joints": [{"name": "a", "offset": [0, 1]}]}, "joint 'a': offset has 2 items; it must have exactly 3 items"),
    ({"joints": [{"name": "a", "offset": [0, 1, 2, 3]}]}, "joint 'a': offset has 4 items; it must have exactly 3 items"),
    ({"joints": [{"name": "a", "rest_rotation": [1, 2]}]},
     "joint 'a': rest_rotation has 2 items; it must have 3 or 4 items: [yaw, pitch, roll] in the hierarchy's "
     "angle unit, or a quaternion [w, x, y, z]"),
    ({"joints": [{"name": ""}]}, "name must not be empty"),
    ({"joints": [{"name": "a", "geometry": {"shape": "box", "size": [1]}}]}, "it must have 2 or 3 items"),
    ({"joints": [{"name": "a", "offset": [0, "1", 2]}]}, "joint 'a': offset[1] must be number"),
    ({"joints": [{"name": "a", "rotate": "q"}]}, "joint 'a': rotate must be x, y, z, ypr, an axis order such as xyz, or an axis [ax, ay, az]; got \"q\""),
    ({"joints": [{"name": "a", "rotate": "xx"}]}, "joint 'a': rotate 'xx' turns twice"),
    ({"joints": [{"name": "a", "translate": "xx"}]}, "joint 'a': translate 'xx' names an axis twice"),
    ({"joints": [{"name": "a", "rotate": [0, 0, 0]}]}, "joint 'a': rotate axis [0, 0, 0] has no direction"),
    ({"joints": [{"name": "a", "colour": "red"}]}, "joint 'a': unknown key 'colour' (known: geometry, limits, name, offset"),
    ({"joints": [{"name": "a"}], "scale": 2}, "hierarchy: unknown key 'scale'"),
    ({"joints": [{"name": "a", "rotate": "x", "limits": [[0, 1], [0, 1]]}]}, "limits has 2 pairs; the joint has 1 value"),
    ({"joints": [{"name": "a", "rotate": "x", "limits": [[1, 0]]}]}, "min 1 above max 0"),
    ({"joints": [{"name": "a", "offset": [0, 1e400, 0]}]}, "joint 'a': offset holds a non-finite number"),
    ({"joints": []}, "hierarchy: joints has 0 items; it must have at least 1 item"),
    ({"joints": [{"name": "a"}], "up": "w"}, 'hierarchy: up must be one of "x", "y", "z"; got "w"'),
    ({"bones": []}, 'hierarchy has no "joints" key (it must have one)'),
    ({"joints": [{"offset": [0, 1, 0]}]}, 'joint 0 has no "name" key (it must have one)'),
    # other fk documents given as the hierarchy say what they are
    ({"root": [0, 10, 0], "l_knee": 30}, "this is an angle set, not a joint hierarchy (give the hierarchy first, "
                                         "and this with -a)"),
    ({"frames": [{"a": 1}], "units": "rad", "times": [0]}, "this is an angle set, not a joint hierarchy"),
    ({"format": "fk-table", "joints": ["a"], "frames": []}, "this is a joint table (what fk pose writes), "
                                                            "not a joint hierarchy"),
    ({"version": 2, "joints": [{"name": "a"}]}, "hierarchy: version must be 1; got 2"),
])
def test_errors_name_the_joint(doc, message):
    with pytest.raises(InputError) as err:
        parse(doc, "h.json")
    assert message in str(err.value)
    assert err.value.source == "h.json"


@pytest.mark.parametrize("text, message", [
    ('{"joints": [{"name": "a", "offset": [NaN, 0, 0]}]}', "NaN is not a number"),
    ('{"joints": [{"name": "a", "offset": [Infinity, 0, 0]}]}', "Infinity is not a number"),
    ('{"joints": [{"name": "a", "name": "b"}]}', "key 'name' appears twice"),
    ('{"joints": [', "invalid JSON"),
    ("\xff\xfe", "not UTF-8"),
])
def test_malformed_files(tmp_path, text, message):
    path = tmp_path / "h.json"
    path.write_bytes(text.encode("latin-1") if text.startswith("\xff") else text.encode())
    with pytest.raises(InputError) as err:
        fkcore.load(path)
    assert message in str(err.value)
    assert err.value.source == str(path)


def test_unknown_extension_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read '.nope'"):
        fkcore.load(tmp_path / "x.nope")
    with pytest.raises(InputError, match="no such file"):
        fkcore.load(tmp_path / "missing.json")


def test_schema_is_shipped_and_describes_every_joint_key():
    schema = json_hierarchy.schema()
    keys = set(schema["definitions"]["joint"]["properties"])
    assert keys == {"name", "parent", "offset", "rotate", "translate", "rest_rotation", "limits", "geometry", "rest_scale"}
    assert schema["definitions"]["joint"]["additionalProperties"] is False


def test_samples_validate_against_the_schema_with_an_independent_validator():
    import jsonschema  # a second, independent implementation of JSON Schema

    from tests.conftest import SAMPLES

    schema = json_hierarchy.schema()
    files = sorted(SAMPLES.glob("*/*.json"))
    hierarchies = [p for p in files if "angles" not in p.name]
    assert len(hierarchies) >= 3
    for path in hierarchies:
        jsonschema.validate(json.loads(path.read_text()), schema)


def test_the_precompiled_validator_is_of_the_shipped_schema():
    from fkcore.formats.json import schema_validator, validator_code

    assert schema_validator.SCHEMA_SHA256 == validator_code.schema_digest(), \
        "schema changed: run python -m fkcore.formats.json.validator_code"


def _verdict(check, doc):
    """(message, rule) of fastjsonschema's refusal of ``doc``, or None."""
    import fastjsonschema

    try:
        check(doc)
        return None
    except fastjsonschema.JsonSchemaValueException as err:
        return err.message, err.rule


def test_the_precompiled_validator_is_what_the_generator_writes():
    from fkcore.formats.json import schema_validator, validator_code

    assert Path(schema_validator.__file__).read_text("utf-8") == validator_code.source(), \
        "run python -m fkcore.formats.json.validator_code"


def test_the_precompiled_validator_takes_decimal_numbers_as_fastjsonschema_does():
    """The compiled module does not import decimal (no Decimal can exist
    before it is loaded): once it is, Decimals are numbers as in
    fastjsonschema's own code, before and after the first validation."""
    import decimal

    import fastjsonschema

    from fkcore.formats.json.schema_validator import validate

    fresh = fastjsonschema.compile(json_hierarchy.schema())
    docs = [{"joints": [{"name": "a", "offset": [decimal.Decimal("0.5"), 0, 1],
                         "rest_scale": [decimal.Decimal("2"), 1, 1]}]},
            {"joints": [{"name": "a", "rest_scale": [decimal.Decimal("-1"), 1, 1]}]},
            {"joints": [{"name": "a", "offset": [decimal.Decimal("1"), "x", 1]}]}]

    verdicts = [_verdict(validate, doc) for doc in docs]
    assert verdicts == [_verdict(fresh, doc) for doc in docs]
    assert verdicts[0] is None and verdicts[1] is not None and verdicts[2] is not None


def test_the_precompiled_validator_judges_as_fastjsonschema_compiling_the_schema():
    import fastjsonschema

    from fkcore.formats.json.schema_validator import validate
    from tests.conftest import SAMPLES

    fresh = fastjsonschema.compile(json_hierarchy.schema())
    good = [json.loads(p.read_text()) for p in sorted(SAMPLES.glob("*/*.json")) if "angles" not in p.name]
    bad = [{}, {"joints": []}, {"joints": [{"name": ""}]}, {"joints": [{"name": "a", "rotate": "yy y"}]},
           {"joints": [{"name": "a", "offset": [1, 2]}]}, {"joints": [{"name": "a", "colour": 1}]},
           {"format": "other", "joints": [{"name": "a"}]}, {"joints": [{"name": "a", "geometry": 7}]},
           {"angle_unit": "grad", "joints": [{"name": "a"}]}]

    for doc in good + bad:
        assert _verdict(validate, doc) == _verdict(fresh, doc), doc
    assert all(_verdict(validate, doc) for doc in bad)
    assert not any(_verdict(validate, doc) for doc in good)
