"""JSON Lines rows put together from pieces are the bytes of orjson.dumps of
each row's dict, whatever the names, cells, columns and precision."""

from __future__ import annotations

import io
import json

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import fkcore
from fkcore import tables
from fkcore.skeleton import Channels, Skeleton
from tests.test_fast_tables import HUMANOID, SETTINGS, outcome, tables_to_write


def _by_dict(skeleton, matrices, spec, joints, times, first):
    positions, tail = tables._blocks(matrices, spec, joints, skeleton, first)
    return tables._jsonl_rows_by_dict(skeleton, positions, tail, spec, joints, times, first)


@SETTINGS
@given(tables_to_write(), st.none() | st.integers(1, 17))
def test_jsonl_rows_are_orjsons_dicts_to_the_byte(case, precision):
    skeleton, matrices, spec, joints, times, first, _ = case
    spec.fmt, spec.precision = "jsonl", precision
    ours = outcome(lambda: tables._jsonl_rows(skeleton, matrices, spec, joints, times, first))
    assert ours == outcome(lambda: _by_dict(skeleton, matrices, spec, joints, times, first))


def test_a_column_named_twice_keeps_what_a_dict_keeps():
    """An attribute named like a fixed column ("x"): the row's dict keeps
    the key's first place and the attribute's value; so do the rows."""
    skeleton = Skeleton(["a", "b"], [-1, 0], np.tile(np.eye(4), (2, 1, 1)), [Channels()] * 2,
                        attributes={"x": ("left", "right")})
    matrices = np.tile(np.eye(4), (3, 2, 1, 1))
    spec = tables.TableSpec(fmt="jsonl", columns=("parent",))
    rows = tables._jsonl_rows(skeleton, matrices, spec, np.arange(2), None, 0)
    assert rows == _by_dict(skeleton, matrices, spec, np.arange(2), None, 0)
    assert json.loads(rows.splitlines()[1]) == {"frame": 0, "joint": "b", "x": "right", "y": 0.0, "z": 0.0,
                                                "parent": "a"}


def test_a_humanoid_table_in_batches_reads_back_as_the_positions():
    skeleton = fkcore.load(HUMANOID).skeleton
    rng = np.random.default_rng(4)
    poses = fkcore.Poses(rng.uniform(-3, 3, (50, skeleton.n_values)), times=np.arange(50) / 30.0)
    world = fkcore.forward(skeleton, poses)
    out = io.BytesIO()
    spec = tables.TableSpec(fmt="jsonl", columns=("quat",))
    tables.write_table(out, skeleton, world, spec, times=poses.times, frame_offset=7)
    rows = [json.loads(line) for line in out.getvalue().splitlines()]
    assert len(rows) == 50 * skeleton.n_joints
    assert list(rows[0]) == tables.header(skeleton, spec, True)
    assert [r["frame"] for r in rows[::skeleton.n_joints]] == list(range(7, 57))
    xyz = np.array([[r["x"], r["y"], r["z"]] for r in rows]).reshape(50, skeleton.n_joints, 3)
    assert np.array_equal(xyz, world[..., 3, :3] + 0.0)          # shortest round-trip text: the same floats
