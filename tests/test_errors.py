"""InputError as scripts see it: the problem and where it is."""

import pytest

import fkcore
from fkcore.errors import InputError
from tests.conftest import SAMPLES


def test_str_of_an_input_error_names_its_file(tmp_path):
    missing = tmp_path / "missing.json"
    with pytest.raises(InputError) as caught:
        fkcore.load(missing)
    assert str(caught.value) == f"{missing}: no such file"
    assert caught.value.message == "no such file" and caught.value.source == str(missing)


def test_an_error_without_a_source_is_its_message():
    assert str(InputError("bad")) == "bad"
    assert str(InputError("bad").with_source("x.json")) == "x.json: bad"


def test_the_command_line_names_the_file_once(tmp_path):
    from tests.hostile import assert_refused, run_in_process

    broken = tmp_path / "b.gltf"
    broken.write_text("{")
    line = assert_refused(run_in_process("pose", broken))
    assert line.count(str(broken)) == 1
    line = assert_refused(run_in_process("pose", SAMPLES / "arm4" / "arm4.json", "-a", tmp_path / "nope.csv"))
    assert line == f"fk: error: {tmp_path / 'nope.csv'}: no such file"
