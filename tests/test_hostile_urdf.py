"""Hostile URDF robots: each is refused with one line naming the file, the
line and the element, exit 2, nothing on stdout, nothing written. The XML
is parsed without expanding entities: no billion laughs, no external
entities read."""

from __future__ import annotations

import os

import pytest

from tests.hostile import assert_refused, run_in_process, run_subprocess, snapshot

BASE = """<?xml version="1.0"?>
<robot name="r">
  <link name="base"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
  <link name="arm"><visual><geometry><mesh filename="arm.stl"/></geometry></visual></link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
"""

LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE robot [
 <!ENTITY lol "lol">
 <!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
 <!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">
 <!ENTITY lol9 "&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;&lol3;">
]>
<robot name="&lol9;"><link name="a"/></robot>
"""

EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE robot [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<robot name="r"><link name="&secret;"/></robot>
"""

# (name, text or a change to BASE (old, new), words the line must hold)
CASES = [
    ("billion laughs", LAUGHS, ("line 3", "entity 'lol'", "does not expand")),
    ("external entity", EXTERNAL, ("line 2", "entity", "does not expand")),
    ("malformed", ("</joint>", "</joint"), ("line 11", "not well-formed")),
    ("xacro", ('<link name="base">', '<xacro:property name="w" value="1"/><link name="base">'),
     ("line 3", "<xacro:property>", "xacro file")),
    ("not a robot", "<?xml version='1.0'?>\n<sdf><model/></sdf>", ("line 2", "<sdf>", "<robot>")),
    ("no links", "<robot name='r'/>", ("line 1", "no <link>")),
    ("unknown parent", ('<parent link="base"/>', '<parent link="bsae"/>'),
     ("line 6", "<parent>", "unknown parent link 'bsae'", "did you mean 'base'")),
    ("no child", ('<child link="arm"/>', ''), ("line 5", "<joint>", "needs <child")),
    ("bad type", ('type="revolute"', 'type="ball"'), ("line 5", "type must be one of")),
    ("no limit", ('<limit lower="-1" upper="1" effort="1" velocity="1"/>', ''), ("line 5", "needs <limit")),
    ("inverted limit", ('lower="-1" upper="1"', 'lower="1" upper="-1"'), ("line 9", "<limit>", "above upper")),
    ("short xyz", ('xyz="0 0 1"', 'xyz="0 0"'), ("line 7", "<origin>", "xyz must be 3 finite numbers")),
    ("nan rpy", ('rpy="0 0 0"', 'rpy="nan 0 0"'), ("line 7", "rpy must be 3 finite numbers")),
    ("huge xyz", ('xyz="0 0 1"', 'xyz="0 0 1e400"'), ("line 7", "finite")),
    ("zero axis", ('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>'), ("line 8", "<axis>", "no direction")),
    ("duplicate link", ('<link name="arm">', '<link name="base">'), ("line 4", "link 'base' is defined twice")),
    ("two roots", ('<joint name="shoulder"', '<link name="extra"/><joint name="shoulder"'),
     ("2 root links", "one tree")),
    ("two parents", ("</robot>", '<link name="c"/><joint name="j2" type="fixed"><parent link="c"/>'
                                 '<child link="arm"/></joint></robot>'), ("already has a parent",)),
    ("joint named like another link", ('name="shoulder"', 'name="base"'), ("line 5", "name of another link")),
    ("negative box", ('size="0.1 0.1 0.1"', 'size="0.1 -1 0.1"'), ("line 3", "<box>", "above 0")),
    ("no geometry", ('<geometry><box size="0.1 0.1 0.1"/></geometry>', ''), ("line 3", "<visual>", "needs <geometry>")),
    ("bad colour", ('<box size="0.1 0.1 0.1"/></geometry>', '<box size="0.1 0.1 0.1"/></geometry>'
                    '<material name="m"><color rgba="1 0 0 7"/></material>'), ("line 3", "<color>", "0 to 1")),
]


def _write(tmp_path, case) -> str:
    text = BASE.replace(*case) if isinstance(case, tuple) else case
    path = tmp_path / "r.urdf"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name, case, words", CASES, ids=[c[0] for c in CASES])
def test_hostile_robots_are_refused_naming_the_file_and_line(tmp_path, name, case, words):
    path = _write(tmp_path, case)
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("pose", path, "-o", tmp_path / "t.csv"), str(path), *words)
    assert snapshot(tmp_path) == before, line


@pytest.mark.parametrize("name, case, words", CASES[:2], ids=[c[0] for c in CASES[:2]])
def test_entities_are_refused_on_stdin_too_fast_and_small(name, case, words):
    outcome = run_subprocess("pose", "-", stdin=case.encode(), memory_mib=1024)
    assert_refused(outcome, "<stdin>", "entity")
    assert outcome.seconds < 20


def _mesh_case(tmp_path, kind):
    path = tmp_path / "robot" / "r.urdf"
    path.parent.mkdir()
    path.write_text(BASE)
    mesh = path.parent / "arm.stl"
    if kind == "missing":
        return path, ("line 4", "'arm.stl' does not exist")
    if kind == "garbage":
        mesh.write_bytes(b"solid x\nfacet normal 0 0 1\n outer loop\n vertex 1 2\n")
        return path, ("line 4", "mesh 'arm.stl'")
    if kind == "folder":
        mesh.mkdir()
        return path, ("line 4", "not a regular file (a folder)")
    if kind == "symlink out":
        (tmp_path / "secret.stl").write_bytes(b"")
        os.symlink(tmp_path / "secret.stl", mesh)
        return path, ("line 4", "outside the URDF's folder", "--allow-external-assets")
    if kind == "dotdot package":
        path.write_text(BASE.replace('filename="arm.stl"', 'filename="package://p/../../secret.stl"'))
        (path.parent / "p").mkdir()
        (tmp_path / "secret.stl").write_bytes(b"")
        return path, ("line 4", "outside")
    if kind == "url":
        path.write_text(BASE.replace('filename="arm.stl"', 'filename="http://example.com/arm.stl"'))
        return path, ("line 4", "not URLs")
    if kind == "suffix":
        path.write_text(BASE.replace('filename="arm.stl"', 'filename="arm.exe"'))
        (path.parent / "arm.exe").write_bytes(b"MZ")
        return path, ("line 4", "cannot read mesh 'arm.exe'")
    raise AssertionError(kind)


@pytest.mark.parametrize("kind", ["missing", "garbage", "folder", "symlink out", "dotdot package", "url", "suffix"])
def test_bad_mesh_files_are_refused(tmp_path, kind):
    path, words = _mesh_case(tmp_path, kind)
    before = snapshot(tmp_path)
    line = assert_refused(run_in_process("mesh", path, "-o", tmp_path / "out.glb"), str(path), *words)
    assert snapshot(tmp_path) == before, line


@pytest.mark.parametrize("value, words", [("nofolder", ("NAME=DIR",)), ("p=/nonexistent/x", ("is not a folder",))])
def test_bad_package_paths_are_refused(tmp_path, value, words):
    path = _write(tmp_path, BASE)
    assert_refused(run_in_process("pose", path, "--package-path", value), "--package-path", *words)


def test_many_elements_are_counted_against_the_limit(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_text("<robot name='r'>" + "<link name='a'/>" * 1 + "<x/>" * 20000 + "</robot>")
    assert_refused(run_in_process("pose", path, "--max-elements", "10000"), str(path), "--max-elements")


def test_deeply_nested_xml_does_not_break_the_reader(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_text("<robot name='r'><link name='a'/>" + "<x>" * 200000 + "</x>" * 200000 + "</robot>")
    outcome = run_in_process("pose", path)
    assert outcome.code == 0, outcome.stderr


@pytest.mark.parametrize("filename", ["package://p/" + "x" * 5000 + ".stl", "y/" * 3000 + "a.stl",
                                      "package://" + "q" * 300 + "/a.stl"])
def test_mesh_names_too_long_for_the_system_are_refused_briefly(tmp_path, filename):
    path = tmp_path / "r.urdf"
    path.write_text(BASE.replace('filename="arm.stl"', f'filename="{filename}"'))
    line = assert_refused(run_in_process("mesh", path, "--allow-external-assets", "-o", tmp_path / "x.glb"),
                          str(path), "line 4")
    assert len(line) < 1000 + len(str(path))


def test_huge_names_are_cut_in_messages(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_text(BASE.replace('<parent link="base"/>', f'<parent link="{"b" * 100000}"/>'))
    line = assert_refused(run_in_process("pose", path), str(path), "line 6", "unknown parent link")
    assert len(line) < 1000 + len(str(path))
