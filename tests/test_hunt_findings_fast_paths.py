"""Findings of a hostile-input hunt against the fast paths (bulk angle-set
reader, bulk table writer, raster triangle fill): each test failed before
its fix."""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import threading
import time
import warnings
from unittest import mock

import numpy as np
import pytest

import fkcore
from fkcore import fast_tables, poses, tables
from fkcore.raster import triangles
from tests.conftest import ROOT, SAMPLES
from tests.in_process import child_environment
from tests.test_fast_tables import READ_SKELETON, _humanoid_angles, bulk_code_always, general_code_only
from tests.test_raster_triangles import box_filtered, dense, drawn, sample_winners

HUMANOID = SAMPLES / "humanoid" / "humanoid.json"


# -- bulk reader: finite values whose sum overflows ------------------------------------------------

def test_the_bulk_reader_says_nothing_of_finite_values_whose_sum_overflows():
    """Two finite values of 1e308 in a column: the bulk reader's finiteness
    check summed them to inf and numpy printed "RuntimeWarning: overflow
    encountered in reduce" on stderr (fk pose showed it for a valid file);
    now it is as quiet as the general reader, and gives the same poses."""
    text = "b\n" + "".join(f"{v}\n" for v in ["1e308", "1e308", "0.5"] * 4)
    with general_code_only():
        general = poses.parse_angles(text, READ_SKELETON, fmt="csv", source="t.csv")
    with bulk_code_always(), warnings.catch_warnings():
        warnings.simplefilter("error")
        assert fast_tables.plain_numbers(text.encode(), 0, ",", 1000) is not None     # the bulk path takes it
        taken = poses.parse_angles(text, READ_SKELETON, fmt="csv", source="t.csv")
    assert taken.values.tobytes() == general.values.tobytes()
