"""URDF visual geometry: placed as pinocchio's visual model places it, mesh
files found through package:// and --package-path, colours carried, and the
robot converted to glTF that the Khronos validator accepts."""

from __future__ import annotations

import json

import numpy as np
import pytest

import fkcore
from fkcore import posing
from tests.conftest import run_fk, validate_gltf

ROBOT = """<?xml version="1.0"?>
<robot name="r">
  <material name="blue"><color rgba="0 0 0.8 1"/></material>
  <link name="base"><visual><origin xyz="0.1 0 0" rpy="0.3 0 0"/><geometry><box size="0.4 0.2 0.1"/></geometry>
    <material name="blue"/></visual></link>
  <link name="arm">
    <visual><origin xyz="0 0 0.25" rpy="0.1 0.2 0.3"/><geometry><cylinder radius="0.05" length="0.5"/></geometry>
      <material name="red"><color rgba="1 0 0 1"/></material></visual>
    <visual><origin xyz="0 0.1 0" rpy="0 0.5 0"/><geometry><mesh filename="package://mypkg/meshes/part.dae"/></geometry></visual>
  </link>
  <link name="hand"><visual><geometry><mesh filename="meshes/part.stl" scale="2 1 0.5"/></geometry></visual>
     <visual><origin xyz="0 0 0.1"/><geometry><sphere radius="0.05"/></geometry></visual>
     <visual><geometry><mesh filename="package://robot/meshes/part.obj"/></geometry></visual></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.05" rpy="0 0 0.4"/>
    <axis xyz="0 1 1"/><limit lower="-1.57" upper="1.57" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="arm"/><child link="hand"/><origin xyz="0 0 0.5"/>
    <axis xyz="0 0 1"/><limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>
</robot>
"""


@pytest.fixture
def robot(tmp_path):
    import trimesh

    folder = tmp_path / "robot"
    (folder / "meshes").mkdir(parents=True)
    (folder / "mypkg" / "meshes").mkdir(parents=True)
    part = trimesh.creation.box((0.1, 0.2, 0.3))
    part.vertices += [0.01, 0.02, 0.03]
    part.export(folder / "meshes" / "part.stl")
    part.export(folder / "meshes" / "part.obj")
    part.export(folder / "mypkg" / "meshes" / "part.dae")
    (folder / "r.urdf").write_text(ROBOT)
    return folder / "r.urdf"


def _posed(path, values, **options):
    scene = fkcore.load(path, **options)
    parts, _ = posing.mesh_parts(scene)
    from fkcore.poses import as_poses

    poses = as_poses({**values, "units": "rad"}, scene.skeleton)
    world = fkcore.forward(scene.skeleton, poses)
    posed = posing.pose_meshes(scene, parts, poses, world)
    return scene, parts, [p[0][0] for p in posed]


def test_visuals_sit_where_pinocchio_places_them(robot):
    pin = pytest.importorskip("pinocchio")
    import trimesh

    values = {"shoulder": 0.7, "slide": 0.15}
    scene, parts, posed = _posed(robot, values)
    model = pin.buildModelFromUrdf(str(robot))
    geometry = pin.buildGeomFromUrdf(model, str(robot), pin.GeometryType.VISUAL,
                                     package_dirs=[str(robot.parent.parent), str(robot.parent)])
    data, gdata = model.createData(), pin.GeometryData(geometry)
    q = pin.neutral(model)
    for name, value in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, gdata, q)
    assert len(parts) == len(geometry.geometryObjects) == 6
    for k, obj in enumerate(geometry.geometryObjects):
        frame = gdata.oMg[k].homogeneous
        # our posed vertices, back in the geometry's own frame
        local = (np.c_[posed[k], np.ones(len(posed[k]))] @ np.linalg.inv(frame).T)[:, :3]
        shape = obj.geometry
        if obj.meshPath and obj.meshPath.endswith((".stl", ".obj", ".dae")):
            expected = trimesh.load(obj.meshPath, force="mesh", process=False).vertices * obj.meshScale
            np.testing.assert_allclose(np.sort(local, axis=0), np.sort(expected, axis=0), atol=1e-6)
        elif type(shape).__name__ == "Box":
            np.testing.assert_allclose(np.abs(local).max(axis=0), shape.halfSide, atol=1e-9)
        elif type(shape).__name__ == "Cylinder":
            np.testing.assert_allclose(np.abs(local[:, 2]).max(), shape.halfLength, atol=1e-9)
            np.testing.assert_allclose(np.hypot(local[:, 0], local[:, 1]).max(), shape.radius, atol=1e-9)
        else:
            assert type(shape).__name__ == "Sphere"
            np.testing.assert_allclose(np.linalg.norm(local, axis=1), shape.radius, atol=1e-9)
    assert [p.color for p in parts[:2]] == [(0.0, 0.0, 0.8, 1.0), (1.0, 0.0, 0.0, 1.0)]


def test_package_path_names_a_package_folder(robot, tmp_path):
    other = tmp_path / "elsewhere" / "meshes"
    other.mkdir(parents=True)
    (robot.parent / "mypkg" / "meshes" / "part.dae").rename(other / "part.dae")
    r = run_fk("mesh", robot, "-o", tmp_path / "a.glb")
    assert r.returncode == 2 and b"--package-path mypkg=DIR" in r.stderr and not (tmp_path / "a.glb").exists()
    r = run_fk("mesh", robot, "--package-path", f"mypkg={tmp_path / 'elsewhere'}", "-o", tmp_path / "a.glb")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "a.glb").stat().st_size > 0


def test_convert_writes_the_posed_and_animated_robot_as_valid_gltf(robot, tmp_path):
    posed, animated = tmp_path / "posed.glb", tmp_path / "animated.glb"
    r = run_fk("convert", robot, "--set", "shoulder=30", "-o", posed)
    assert r.returncode == 0, r.stderr
    angles = tmp_path / "a.json"
    angles.write_text(json.dumps({"frames": [{"shoulder": 0, "slide": 0}, {"shoulder": 45, "slide": 0.1},
                                             {"shoulder": -30, "slide": 0.2}]}))
    r = run_fk("convert", robot, "-a", angles, "-o", animated)
    assert r.returncode == 0, r.stderr
    for report in validate_gltf(posed, animated):
        assert report["numErrors"] == 0, report
    import struct

    data = posed.read_bytes()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    colors = [m.get("pbrMetallicRoughness", {}).get("baseColorFactor") for m in doc.get("materials", [])]
    assert [0.0, 0.0, 0.8, 1.0] in colors and [1.0, 0.0, 0.0, 1.0] in colors
    # the skeleton goes along, one node per link; its animation holds the angle set's frames
    from fkcore.sampling import animation_poses

    ours = fkcore.load(robot).skeleton
    written = fkcore.load(animated)
    assert set(ours.names) <= set(written.skeleton.names)
    poses = animation_poses(written, None, [1 / 30, 2 / 30], None)
    world = fkcore.forward(written.skeleton, poses)
    expected = fkcore.forward(ours, [{"shoulder": 45, "slide": 0.1}, {"shoulder": -30, "slide": 0.2}])
    for name in ours.names:
        np.testing.assert_allclose(world[:, written.skeleton.index[name]], expected[:, ours.index[name]], atol=1e-6)


def test_mesh_files_outside_the_folder_are_refused(robot, tmp_path):
    from tests.hostile import assert_refused, run_in_process

    text = ROBOT.replace("meshes/part.stl", "../outside.stl")
    (tmp_path / "outside.stl").write_bytes((robot.parent / "meshes" / "part.stl").read_bytes())
    robot.write_text(text)
    line = assert_refused(run_in_process("mesh", robot, "-o", tmp_path / "x.glb"), str(robot), "line 11",
                          "outside")
    assert not (tmp_path / "x.glb").exists(), line
    r = run_fk("mesh", robot, "--allow-external-assets", "-o", tmp_path / "x.glb")
    assert r.returncode == 0, r.stderr
    robot.write_text(ROBOT.replace("package://robot/meshes/part.obj", "package://robot/../../outside.stl"))
    assert_refused(run_in_process("mesh", robot, "-o", tmp_path / "y.glb"), "outside")
    assert not (tmp_path / "y.glb").exists()


def _collada_triangle(meter: str, size: float) -> str:
    """A COLLADA file of one triangle with legs ``size`` long in its unit,
    ``<unit meter>`` saying how many meters that unit is."""
    return f"""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="u" meter="{meter}"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries><geometry id="g"><mesh>
    <source id="p"><float_array id="pa" count="9">0 0 0 {size} 0 0 0 {size} 0</float_array>
      <technique_common><accessor source="#pa" count="3" stride="3"><param name="X" type="float"/>
        <param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
    <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
    <triangles count="1"><input semantic="VERTEX" source="#v" offset="0"/><p>0 1 2</p></triangles>
  </mesh></geometry></library_geometries>
  <library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""


def _one_mesh_robot(folder, mesh_name: str):
    folder.mkdir(exist_ok=True)
    path = folder / f"{mesh_name}.urdf"
    path.write_text(f"""<?xml version="1.0"?><robot name="r"><link name="base"><visual>
      <origin xyz="0.5 0 0"/><geometry><mesh filename="{mesh_name}" scale="1 2 1"/></geometry></visual></link></robot>""")
    return path


def test_a_collada_meshs_unit_is_applied_as_rviz_and_gazebo_do(tmp_path):
    """URDF lengths are meters; a DAE exported in centimetres (``<unit
    meter="0.01">``) is scaled to them, as RViz and Gazebo read it (assimp
    alone, as pinocchio's loader uses it, leaves it 100 times too large)."""
    import trimesh

    (tmp_path / "cm.dae").write_text(_collada_triangle("0.01", 100.0))
    (tmp_path / "m.dae").write_text(_collada_triangle("1", 1.0))
    trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False).export(tmp_path / "m.stl")
    placed = {name: _posed(_one_mesh_robot(tmp_path, name), {})[2][0] for name in ("cm.dae", "m.dae", "m.stl")}
    np.testing.assert_allclose(placed["m.stl"], [[0.5, 0, 0], [1.5, 0, 0], [0.5, 2, 0]], atol=1e-12)
    for name in ("cm.dae", "m.dae"):
        np.testing.assert_allclose(np.sort(placed[name], axis=0), np.sort(placed["m.stl"], axis=0), atol=1e-12)


@pytest.mark.parametrize("meter", ["0", "-0.01", "nan", "1e400"])
def test_a_collada_unit_that_is_no_length_is_one_line(tmp_path, meter):
    (tmp_path / "bad.dae").write_text(_collada_triangle(meter, 1.0))
    robot = _one_mesh_robot(tmp_path, "bad.dae")
    out = tmp_path / "out.glb"
    done = run_fk("mesh", robot, "-o", out)
    assert done.returncode == 2
    lines = done.stderr.decode().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fk: error: {robot}: ") and "'bad.dae'" in lines[0], lines
    assert "not a positive length" in lines[0] or "cannot read" in lines[0]
    assert not out.exists()
