"""Hostile inputs found in the fifth hunt (fk diff / fk check's joint
tables, fk plot's drawing work, fk check --junit), each pinned here: fk
refuses them in one line (or reads them right), within its limits."""

from __future__ import annotations

import pytest

from tests.hostile import assert_refused, run_in_process


def _parquet(path, columns: dict, **write):
    import pyarrow as pa
    import pyarrow.parquet as pq

    pq.write_table(pa.table(columns), path, **write)
    return path


# -- Parquet frames of uint64 past int64 ---------------------------------------------------------------------------

def test_a_uint64_parquet_frame_beyond_int64_is_refused_not_wrapped(tmp_path):
    """Frame 2**64 - 1 (uint64) was cast to int64 -1 and matched the other
    table's frame -1: the two compared equal. CSV refuses the same frame."""
    import pyarrow as pa

    wide = _parquet(tmp_path / "wide.parquet", {"frame": pa.array([2**64 - 1], pa.uint64()), "joint": ["a"],
                                                "x": [1.0]})
    (tmp_path / "minus.csv").write_text("frame,joint,x\n-1,a,1\n")
    assert_refused(run_in_process("diff", wide, tmp_path / "minus.csv"), str(wide),
                   "row 1: frame 18446744073709551615 is beyond what fk compares (a 64-bit integer)")


def test_uint64_parquet_frames_within_int64_are_read(tmp_path):
    import pyarrow as pa

    table = _parquet(tmp_path / "u.parquet", {"frame": pa.array([0, 2**63 - 1], pa.uint64()), "joint": ["a", "a"],
                                              "x": [1.0, 2.0]})
    (tmp_path / "t.csv").write_text("frame,joint,x\n0,a,1\n9223372036854775807,a,2\n")
    outcome = run_in_process("diff", table, tmp_path / "t.csv")
    assert outcome.code == 0, outcome.stderr
