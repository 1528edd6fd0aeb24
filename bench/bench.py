"""fk benchmark: every speed figure of the project in one run, as ratios.

Run:  .venv/bin/python bench/bench.py                (about a minute)
      .venv/bin/python bench/bench.py --quick        (smaller, for a smoke test)
      .venv/bin/python bench/bench.py --kinematics   (only the forward-kinematics figures)

Absolute times on shared machines are noise; each figure is printed beside a
baseline measured in the same run, and the ratio is what to read:

* fkcore.forward against the plain numpy baseline: local matrices built in
  closed form with vectorised trig over all frames and joints, then
  ``world[:, j] = local[:, j] @ world[:, parent[j]]`` joint by joint.
* one pose (microseconds per call) of the humanoid and of a tree of 100
  hinges about arbitrary axes, fkcore against the same baseline at one frame.
* many frames of those two trees against compiled peers:
  UsdSkel.ConcatJointTransforms once per frame on precomputed local
  matrices, and pinocchio's forwardKinematics once per frame (hinges about
  arbitrary axes, JointModelRevoluteUnaligned).
* CSV table writing, rows per second at full round-trip precision.
* ``fk pose`` CSV -> CSV on a long humanoid angle set (read, forward,
  write) beside polars reading the same angle set and writing the same rows
  (bench/pose_tables.py; ``--against REV`` adds that git revision's fkcore).
* ``fk --version`` and ``fk pose samples/arm4 ...`` wall time against
  ``python -c "import numpy"``.
* CesiumMan's mesh silhouette (the triangles ``fk plot --mesh`` draws):
  fk's triangle fill against skia-python's anti-aliased fill of the same
  triangles on a Surface of the same size.

Each timing is the median of several repeats after a warm-up. The
forward-kinematics figures (fkcore.forward as a library caller has it) run
with numpy's default, huge pages asked for; the figures of fk's commands
(tables, meshes, USD, plots; their subprocesses) run as the fk command does,
huge pages off (cli/main.py's entry() sets NUMPY_MADVISE_HUGEPAGE=0), for
fk and its numpy-based peers alike.
"""

from __future__ import annotations

import argparse
import io
import os
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fkcore  # noqa: E402
from fkcore.formats.json import parse  # noqa: E402
from fkcore.tables import TableSpec, write_table  # noqa: E402
from pose_tables import bench_pose_tables  # noqa: E402  (bench/, beside this file)
from usd_skinning import bench_usd_skinning  # noqa: E402
import report  # noqa: E402
from timing import in_turn, median_time, per_second, speedup, spread  # noqa: E402


def baseline_forward(skeleton, values: np.ndarray) -> np.ndarray:
    """Closed-form local matrices (vectorised trig), then a per-joint matmul."""
    n_frames, n_joints = values.shape[0], skeleton.n_joints
    local = np.broadcast_to(skeleton.rest_local, (n_frames, n_joints, 4, 4)).copy()
    kinds: dict[tuple, list[int]] = {}
    for j, ch in enumerate(skeleton.channels):
        kinds.setdefault(("axis" if isinstance(ch.rotate, tuple) else ch.rotate, ch.translate), []).append(j)
    for (rot, move), joints in kinds.items():
        js = np.array(joints)
        start = skeleton.value_start[js]
        m = np.zeros((n_frames, len(js), 4, 4))
        m[..., 3, 3] = 1.0
        if rot == "ypr":
            y, p, r = (values[:, start + k] for k in range(3))
            cy, sy, cp, sp, cr, sr = np.cos(y), np.sin(y), np.cos(p), np.sin(p), np.cos(r), np.sin(r)
            # R_z(r) R_x(p) R_y(y), row vectors
            m[..., 0, 0] = cr * cy + sr * sp * sy
            m[..., 0, 1] = sr * cp
            m[..., 0, 2] = -cr * sy + sr * sp * cy
            m[..., 1, 0] = -sr * cy + cr * sp * sy
            m[..., 1, 1] = cr * cp
            m[..., 1, 2] = sr * sy + cr * sp * cy
            m[..., 2, 0] = cp * sy
            m[..., 2, 1] = -sp
            m[..., 2, 2] = cp * cy
            n_rot = 3
        elif rot in ("x", "y", "z"):
            a = values[:, start]
            c, s = np.cos(a), np.sin(a)
            i, k = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[rot]
            for d in range(3):
                m[..., d, d] = 1.0
            m[..., i, i] = c
            m[..., k, k] = c
            m[..., i, k] = s
            m[..., k, i] = -s
            n_rot = 1
        elif rot == "axis":
            # Rodrigues, row vectors: c I + (1 - c) u u^T + s [u]x^T
            u = np.array([skeleton.channels[j].rotate for j in joints])          # (J, 3), unit
            a = values[:, start]
            c, s = np.cos(a)[..., None, None], np.sin(a)[..., None, None]
            skew = np.zeros((len(js), 3, 3))
            skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = u[:, 2], -u[:, 1], u[:, 0]
            skew = skew - skew.transpose(0, 2, 1)
            outer = u[:, :, None] * u[:, None, :]
            m[..., :3, :3] = c * (np.eye(3) - outer) + outer + s * skew
            n_rot = 1
        elif rot is None:
            for d in range(3):
                m[..., d, d] = 1.0
            n_rot = 0
        else:
            raise NotImplementedError(rot)
        if move == "xyz":
            for k in range(3):
                m[..., 3, k] = values[:, start + n_rot + k]
        elif move is not None:
            raise NotImplementedError(move)
        local[:, js] = m @ skeleton.rest_local[js]
    world = np.empty_like(local)
    for j in range(n_joints):
        p = skeleton.parents[j]
        world[:, j] = local[:, j] if p < 0 else local[:, j] @ world[:, p]
    return world


# -- trees -------------------------------------------------------------------------

def generated_tree(n_joints: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    joints = [{"name": "j0", "rotate": "ypr"}]
    for i in range(1, n_joints):
        joints.append({"name": f"j{i}", "parent": f"j{int(rng.integers(max(0, i - 4), i))}",
                       "offset": rng.normal(size=3).tolist(), "rotate": "ypr"})
    return parse({"joints": joints}).skeleton


def axis_tree(n_joints: int, seed: int = 0):
    """A tree of ``n_joints`` hinges, each about its own arbitrary axis
    (JSON ``"rotate": [ax, ay, az]``), parents among the four before."""
    rng = np.random.default_rng(seed)
    joints = [{"name": "j0", "rotate": rng.normal(size=3).tolist()}]
    for i in range(1, n_joints):
        joints.append({"name": f"j{i}", "parent": f"j{int(rng.integers(max(0, i - 4), i))}",
                       "offset": rng.normal(size=3).tolist(), "rotate": rng.normal(size=3).tolist()})
    return parse({"joints": joints}).skeleton


def random_values(skeleton, n_frames: int, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, size=(n_frames, skeleton.n_values))


def bench_forward(trees, frame_counts, repeats):
    print("fkcore.forward, joint-frames per second (median), beside the plain numpy baseline")
    print(f"  {'tree':<12} {'joints':>6} {'frames':>8} {'fkcore':>12} {'baseline':>12} {'ratio':>7}")
    for name, skeleton in trees:
        for n in frame_counts:
            values = random_values(skeleton, n)
            poses = fkcore.Poses(values)
            reps = repeats if n >= 1000 else repeats * 20
            ours_t, base_t = in_turn([lambda: fkcore.forward(skeleton, poses),
                                      lambda: baseline_forward(skeleton, values)], reps)
            ours, base = statistics.median(ours_t), statistics.median(base_t)
            if n == frame_counts[-1]:
                np.testing.assert_allclose(fkcore.forward(skeleton, poses), baseline_forward(skeleton, values),
                                           atol=1e-9)
            jf = n * skeleton.n_joints
            print(f"  {name:<12} {skeleton.n_joints:>6} {n:>8} {jf / ours / 1e6:>10.2f} M {jf / base / 1e6:>10.2f} M"
                  f" {base / ours:>6.1f}x")
            if n == frame_counts[-1] and name in ("humanoid", "axis-100"):
                report.add(f"forward, {name} ({skeleton.n_joints} joints) x {n:,} frames",
                           per_second(ours_t, jf) + " M joint-frames/s",
                           "numpy chain " + per_second(base_t, jf) + " M", speedup(ours_t, base_t), "")


def bench_one_pose(cases, rounds: int = 7, calls: int = 1000):
    """One pose per call: fkcore.forward beside the plain numpy chain,
    microseconds per call, timed in turn."""
    print("\none pose per call, us (median, min-max over rounds), beside the plain numpy baseline")
    for name, skeleton in cases:
        values = random_values(skeleton, 1)
        poses = fkcore.Poses(values)
        np.testing.assert_allclose(fkcore.forward(skeleton, poses), baseline_forward(skeleton, values), atol=1e-9)
        ours, base = in_turn([lambda: fkcore.forward(skeleton, poses),
                                    lambda: baseline_forward(skeleton, values)], rounds, calls)
        print(f"  {name:<12} ({skeleton.n_joints:>3} joints): fkcore {spread(ours, 1e6)} us, "
              f"baseline {spread(base, 1e6)} us, fkcore {speedup(ours, base)} as fast")
        if name != "ypr-100":
            report.add(f"one pose, {name} ({skeleton.n_joints} joints)", spread(ours, 1e6) + " us",
                       "numpy chain " + spread(base, 1e6) + " us", speedup(ours, base),
                       "at least 2x" + (" (aim: 20 us)" if name == "humanoid" else ""))


def pinocchio_model(skeleton):
    """A pinocchio model of ``skeleton``'s hinges about arbitrary axes
    (JointModelRevoluteUnaligned), its placements the rest transforms: the
    column-vector transposes of fk's row-vector ones."""
    import pinocchio

    model = pinocchio.Model()
    ids = []
    for j, ch in enumerate(skeleton.channels):
        rest = skeleton.rest_local[j]
        placement = pinocchio.SE3(np.ascontiguousarray(rest[:3, :3].T), rest[3, :3].copy())
        parent = 0 if skeleton.parents[j] < 0 else ids[skeleton.parents[j]]
        joint = pinocchio.JointModelRevoluteUnaligned(np.array(ch.rotate, dtype=np.float64))
        ids.append(model.addJoint(parent, joint, placement, skeleton.names[j]))
    return model, ids


def bench_many_frames_peers(cases, n_frames: int, rounds: int):
    """Many frames of a tree against compiled peers, joint-frames per second:
    UsdSkel.ConcatJointTransforms once per frame on precomputed local
    matrices (not timed: fkcore.local_transforms), and pinocchio's
    forwardKinematics once per frame on a model of the same hinges about
    arbitrary axes (only trees of such hinges), each timed in turn with
    fkcore.forward on the same frames."""
    from pxr import UsdSkel, Vt

    try:
        import pinocchio
    except ImportError:
        pinocchio = None
    print(f"\nmany frames ({n_frames:,}) against compiled peers, M joint-frames/s (median, min-max over rounds)")
    for name, skeleton in cases:
        values = random_values(skeleton, n_frames)
        poses = fkcore.Poses(values)
        jf = n_frames * skeleton.n_joints
        topology = UsdSkel.Topology(Vt.IntArray([int(p) for p in skeleton.parents]))
        local = fkcore.local_transforms(skeleton, poses)
        vt_local = [Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(m)) for m in local]
        usd = UsdSkel.ConcatJointTransforms(topology, vt_local[-1])
        np.testing.assert_allclose(np.array(usd), fkcore.forward(skeleton, poses)[-1], atol=1e-9)
        fns = [lambda: fkcore.forward(skeleton, poses),
               lambda: [UsdSkel.ConcatJointTransforms(topology, m) for m in vt_local]]
        labels = ["fkcore.forward", "UsdSkel ConcatJointTransforms loop"]
        if pinocchio is not None and all(isinstance(ch.rotate, tuple) and ch.translate is None
                                         for ch in skeleton.channels):
            model, ids = pinocchio_model(skeleton)
            data = model.createData()
            frames = [np.ascontiguousarray(v) for v in values]
            pinocchio.forwardKinematics(model, data, frames[-1])
            np.testing.assert_allclose(data.oMi[ids[-1]].translation, fkcore.forward(skeleton, poses)[-1, -1, 3, :3],
                                       atol=1e-9)

            def with_pinocchio():
                for q in frames:
                    pinocchio.forwardKinematics(model, data, q)

            fns.append(with_pinocchio)
            labels.append("pinocchio forwardKinematics loop")
        times = in_turn(fns, rounds, 1)
        print(f"  {name} ({skeleton.n_joints} joints):")
        for label, t in zip(labels, times):
            versus = "" if t is times[0] else f"; fkcore {speedup(times[0], t)} as fast"
            print(f"    {label:<36} {per_second(t, jf)} M{versus}")
            if t is not times[0]:
                goal = ("at least UsdSkel's; aim: pinocchio's" if name == "axis-100" else "keep the lead") \
                    if "UsdSkel" in label else "aim: par"
                report.add(f"forward, {name} x {n_frames:,} frames, against a compiled peer",
                           per_second(times[0], jf) + " M joint-frames/s",
                           f"{label.replace(' loop', '')} {per_second(t, jf)} M", speedup(times[0], t), goal)
    if pinocchio is None:
        print("  (pinocchio: not installed, pip install pin)")


def bench_table(skeleton, n_frames, repeats):
    world = fkcore.forward(skeleton, fkcore.Poses(random_values(skeleton, n_frames)))
    rows = n_frames * skeleton.n_joints

    def write():
        write_table(io.BytesIO(), skeleton, world, TableSpec(fmt="csv"))

    def write_parquet():
        table_bytes(skeleton, world, TableSpec(fmt="parquet"))

    from fkcore.parquet import table_bytes

    t_all, tp_all = in_turn([write, write_parquet], repeats)
    t, tp = statistics.median(t_all), statistics.median(tp_all)
    print(f"\nCSV table, full round-trip precision: {rows / t / 1e6:.2f} M rows/s "
          f"({rows:,} rows: {n_frames:,} frames x {skeleton.n_joints} joints); "
          f"Parquet {rows / tp / 1e6:.2f} M rows/s ({t / tp:.1f}x CSV's)")
    report.add(f"writing a joint table, {rows:,} rows, full precision", "CSV " + per_second(t_all, rows, digits=2)
               + " M rows/s", "", "", "at least 1 M rows/s (aim: 3 M)")
    report.add("the same table as Parquet", per_second(tp_all, rows, digits=2) + " M rows/s",
               "", "", "")


def as_installed(drop=()) -> dict:
    """The environment for timing fk's commands as installed: bytecode cached.
    A session may set PYTHONDONTWRITEBYTECODE, which recompiles fk's modules
    at every start (an editable install has no bytecode until a run writes
    it: the warm-up runs do). ``drop``: more variables left out."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE" and k not in drop}


def bench_cli(repeats):
    arm4 = ROOT / "samples" / "arm4"
    fk = [sys.executable, "-m", "fk_cli.main"]
    commands = {
        'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
        "fk --version": fk + ["--version"],
        "fk pose samples/arm4": fk + ["pose", str(arm4 / "arm4.json"), "-a", str(arm4 / "arm4.angles.csv")],
    }
    env = as_installed()
    runs = in_turn([lambda cmd=cmd: subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT, env=env)
                    for cmd in commands.values()], repeats, warmup=2)
    base = runs[0]
    print("\nwall time of a command, ms, median (min-max), against python -c \"import numpy\" in the same rounds")
    for label, t in zip(commands, runs):
        print(f"  {label:<28} {spread(t, 1e3)}  {speedup(base, t)} its time")
    for label, t, goal in [("fk pose samples/arm4 ...", runs[2], "at most 1.3x numpy's time"),
                           ("fk --version", runs[1], "")]:
        report.add(f"`{label}` wall time", spread(t, 1e3) + " ms", 'python -c "import numpy" ' + spread(base, 1e3)
                   + " ms", speedup(base, t) + " numpy's time", goal)


def bench_gltf(repeats):
    """Animated glTF: sampling plus forward, and skinning, on the largest sample."""
    from fkcore.formats.gltf.meshes import mesh_parts
    from fkcore.meshes import pose_part
    from fkcore.sampling import animation_poses

    path = ROOT / "samples" / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    scene = fkcore.load(path)
    anim = scene.animations[0]
    times = list(np.linspace(anim.start, anim.end, 3000))
    pose = median_time(lambda: fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None)), repeats)
    parts, _ = mesh_parts(scene)
    world = fkcore.forward(scene.skeleton, animation_poses(scene, None, times, None))
    bare = [replace(p, normals=None) for p in parts]
    rounds = in_turn([lambda: [pose_part(p, world) for p in parts], lambda: [pose_part(p, world) for p in bare],
                           lambda: [dense_skinning(p, world) for p in parts]], repeats)
    verts = sum(len(p.positions) for p in parts)
    print(f"\nglTF {path.name} ({scene.skeleton.n_joints} nodes, {verts} skinned vertices):")
    print(f"  animation sampling + forward: {len(times) / pose:,.0f} frames/s ({len(times)} frames)")
    rate = [len(times) * verts / np.array(r) / 1e6 for r in rounds]
    for label, r in zip(["fk skinning, positions and normals", "fk skinning, positions only",
                         "dense numpy, positions (one BLAS matmul)"], rate):
        print(f"  {label:<42} {np.median(r):5.1f} M vertex-frames/s (min-max {r.min():.1f}-{r.max():.1f})")
    ratio = [np.array(rounds[2]) / np.array(rounds[k]) for k in (0, 1)]
    print(f"  fk against dense numpy: {np.median(ratio[0]):.2f}x with normals ({ratio[0].min():.2f}-{ratio[0].max():.2f}), "
          f"{np.median(ratio[1]):.2f}x positions only ({ratio[1].min():.2f}-{ratio[1].max():.2f})")
    amount = len(times) * verts
    peer = "dense numpy (one BLAS product, positions) " + per_second(rounds[2], amount) + " M"
    report.add(f"glTF {path.stem} skinning, {len(times):,} frames, positions",
               per_second(rounds[1], amount) + " M vertex-frames/s", peer, speedup(rounds[1], rounds[2]),
               "at least the dense product")
    report.add("... positions and normals", per_second(rounds[0], amount) + " M vertex-frames/s", peer,
               speedup(rounds[0], rounds[2]), "")
    bench_mesh_writing(scene, parts, world[:120], repeats)


def dense_skinning(part, world):
    """The peer of fk's skinning: positions as one dense BLAS product of
    (vertices, 4 joints) weighted rest points with every frame's joint
    matrices, (4 joints, 3 frames), float64, left in its (V, F, 3) layout."""
    m = part.inverse_bind[None] @ world[:, part.skin_joints]                 # (F, S, 4, 4)
    n_vertices, n_skin = len(part.positions), len(part.skin_joints)
    dense = np.zeros((n_vertices, n_skin))
    for k in range(part.influences.shape[1]):
        np.add.at(dense, (np.arange(n_vertices), part.influences[:, k]), part.weights[:, k])
    lifted = dense[:, :, None] * np.hstack([part.positions, np.ones((n_vertices, 1))])[:, None, :]
    joints = m[..., :3].transpose(1, 2, 0, 3).reshape(n_skin * 4, -1)         # (4 S, 3 F)
    return (lifted.reshape(n_vertices, -1) @ joints).reshape(n_vertices, -1, 3)


def bench_mesh_writing(scene, parts, world, repeats):
    """One posed frame to GLB bytes: fk's glTF writer beside trimesh's GLB
    export of the same meshes (what fk mesh used before it had one writer)."""
    import trimesh

    from fkcore import posing
    from fkcore.formats.gltf.writer import encode_meshes
    from fkcore.formats.meshfiles.trimesh_writer import to_trimesh
    from fkcore.poses import Poses

    poses = Poses(np.zeros((1, scene.skeleton.n_values)))
    posed = posing.pose_meshes(scene, parts, poses, world[:1])
    meshes = posing.frame_meshes(parts, posed, 0)

    def with_trimesh():
        out = trimesh.Scene()
        for mesh in meshes:
            out.add_geometry(to_trimesh(mesh), node_name=mesh.name, geom_name=mesh.name)
        return out.export(file_type="glb")

    ours_t, theirs_t = in_turn([lambda: encode_meshes(meshes), with_trimesh], repeats)
    print(f"  one posed frame to GLB: fk's writer {spread(ours_t, 1e3, 2)} ms, trimesh's export "
          f"{spread(theirs_t, 1e3, 2)} ms (fk {speedup(ours_t, theirs_t)} as fast)")
    report.add("one posed CesiumMan frame to GLB", spread(ours_t, 1e3, 2) + " ms",
               "trimesh's GLB export " + spread(theirs_t, 1e3, 2) + " ms", speedup(ours_t, theirs_t), "")


def bench_usd(repeats):
    """A UsdSkel stage (60 joints, a sample at each of 1,000 time codes): fk
    against UsdSkel's ComputeJointWorldTransforms looped over the same codes,
    posing alone and with opening the stage, and opening it to pose one time
    (fk then reads two samples per attribute); the ratio per round."""
    import tempfile

    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    from fkcore.sampling import animation_poses

    rng = np.random.default_rng(0)
    n, k = 60, 1000
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / "bench.usdc")
        stage = Usd.Stage.CreateNew(path)
        stage.SetStartTimeCode(1)
        stage.SetEndTimeCode(k)
        UsdSkel.Root.Define(stage, "/R")
        skel = UsdSkel.Skeleton.Define(stage, "/R/S")
        joints = ["j0"]
        for i in range(1, n):
            joints.append(joints[int(rng.integers(max(0, i - 3), i))] + f"/j{i}")
        skel.CreateJointsAttr(joints)
        rest = Vt.Matrix4dArray([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(*rng.normal(size=3))) for _ in joints])
        skel.CreateRestTransformsAttr(rest)
        skel.CreateBindTransformsAttr(rest)     # not used here; UsdSkel warns without them
        anim = UsdSkel.Animation.Define(stage, "/R/S/A")
        anim.CreateJointsAttr(joints)
        for t in range(1, k + 1):
            anim.CreateTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(rng.normal(size=(n, 3)).astype(np.float32)), t)
            q = rng.normal(size=(n, 4))
            q /= np.linalg.norm(q, axis=1, keepdims=True)
            anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(*x) for x in q]), t)
            anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * n), t)
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        stage.GetRootLayer().Save()
        codes = [float(c) for c in range(1, k + 1)]
        one = [k / 2 + 0.5]                    # fk pose --time T: one time between two samples
        scene = fkcore.load(path)
        query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/R/S")))

        def ours_pose():
            return fkcore.forward(scene.skeleton, animation_poses(scene, None, codes, None))

        def usdskel_pose():
            return [query.ComputeJointWorldTransforms(UsdGeom.XformCache(c), False) for c in codes]

        def ours_open(times):
            s = fkcore.load(path)
            return fkcore.forward(s.skeleton, animation_poses(s, None, times, None))

        def usdskel_open(times):
            st = Usd.Stage.Open(path)
            q = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(st.GetPrimAtPath("/R/S")))
            return [q.ComputeJointWorldTransforms(UsdGeom.XformCache(c), False) for c in times]

        rounds = in_turn([ours_pose, usdskel_pose, lambda: ours_open(codes), lambda: usdskel_open(codes),
                                     lambda: ours_open(one), lambda: usdskel_open(one)], repeats * 3)
        commands = usd_commands(path, one[0])
        env = as_installed()
        # the floor of any numpy-based command: its imports, before it reads a byte of the stage
        commands["imports"] = [sys.executable, "-c", "import numpy; from pxr import Usd, UsdGeom, UsdSkel"]
        whole = in_turn([lambda cmd=cmd: subprocess.run(cmd, check=True, capture_output=True, env=env)
                         for cmd in commands.values()], repeats, warmup=2)
    print(f"\nUSD, {n} joints x 1,000 time codes (median, min-max over {repeats * 3} rounds):")
    for label, (ours, theirs) in (("posing", rounds[0:2]), ("opening the stage and posing", rounds[2:4]),
                                  ("opening the stage and posing one time (--time)", rounds[4:6])):
        print(f"  {label}: fk {spread(ours, 1e3)} ms, UsdSkel {spread(theirs, 1e3)} ms; "
              f"fk {speedup(ours, theirs)} as fast")
        peer = "UsdSkel " + ("SkeletonQuery " if label == "posing" else "opening + SkeletonQuery ")
        report.add(f"USD, {n} joints x {k:,} time codes: {label}", spread(ours, 1e3) + " ms",
                   peer + spread(theirs, 1e3) + " ms", speedup(ours, theirs),
                   "faster than UsdSkel" if label == "posing" else "at least UsdSkel's")
    ours, theirs, imports = whole
    print(f"  the whole command, `fk pose STAGE --time T` beside a UsdSkel script printing the same rows: "
          f"fk {spread(ours, 1e3)} ms, the script {spread(theirs, 1e3)} ms; fk {speedup(ours, theirs)} as fast")
    print(f"  `import numpy` and pxr's modules alone: {spread(imports, 1e3)} ms, "
          f"{speedup(imports, theirs)} as fast as the whole script")
    report.add(f"USD, {n} joints x {k:,} time codes: `fk pose STAGE --time T`, the whole command",
               spread(ours, 1e3) + " ms", "a UsdSkel script printing the same CSV " + spread(theirs, 1e3) + " ms",
               speedup(ours, theirs), "")
    report.add("USD: `import numpy` and pxr's Usd, UsdGeom, UsdSkel alone (the floor of a numpy-based command)",
               spread(imports, 1e3) + " ms", "the same UsdSkel script " + spread(theirs, 1e3) + " ms",
               speedup(imports, theirs), "")


# A user's alternative to ``fk pose STAGE --time T``: UsdSkel's own query,
# the joints' world positions printed as fk prints them (argv: stage, time).
_USDSKEL_SCRIPT = """
import sys
from pxr import Usd, UsdGeom, UsdSkel
stage = Usd.Stage.Open(sys.argv[1])
time = float(sys.argv[2])
skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
query = UsdSkel.Cache().GetSkelQuery(skel)
world = query.ComputeJointWorldTransforms(UsdGeom.XformCache(time), False)
rows = ["frame,joint,x,y,z,time,short_name"]
for name, m in zip(query.GetJointOrder(), world):
    t = m.ExtractTranslation()
    rows.append(f"0,{name},{t[0]!r},{t[1]!r},{t[2]!r},{time!r},{name.rsplit('/', 1)[-1]}")
print("\\n".join(rows))
"""


def usd_commands(path: str, time: float) -> dict:
    """fk's command and the UsdSkel script, each printing the joints' rows
    at ``time`` (checked first to name the same joints at the same places)."""

    commands = {"fk": [sys.executable, "-m", "fk_cli.main", "pose", path, "--time", repr(time)],
                "usdskel": [sys.executable, "-c", _USDSKEL_SCRIPT, path, repr(time)]}
    outputs = {name: subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT).stdout
               for name, cmd in commands.items()}
    rows = {name: [line.split(",") for line in text.splitlines()[1:]] for name, text in outputs.items()}
    assert [r[1] for r in rows["fk"]] == [r[1] for r in rows["usdskel"]], "the two name other joints"
    ours, theirs = (np.array([r[2:5] for r in rows[name]], float) for name in ("fk", "usdskel"))
    # (between two samples USD interpolates in float, as the tests allow for)
    np.testing.assert_allclose(ours, theirs, atol=1e-6 * float(np.abs(theirs).max()), rtol=0)
    return commands


def smooth_values(skeleton, n_frames: int, seed: int = 2) -> np.ndarray:
    """Every value a slow sinusoid of its own frequency and phase (30 frames
    a second): motion as an animation has it, for the trace plot."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames)[:, None] / 30.0
    freq = rng.uniform(0.1, 0.5, skeleton.n_values)
    phase = rng.uniform(0, 2 * np.pi, skeleton.n_values)
    return 0.4 * np.sin(2 * np.pi * freq * t + phase)


def bench_plot(repeats):
    """fk plot at 1024x768: a 1,000-frame trace of the left hand and a
    100-frame contact sheet, each beside computing its frames ten times
    (the issue's yardstick), then writing the PNG."""
    import tempfile

    from fkcore import plot

    humanoid = fkcore.load(ROOT / "samples" / "humanoid" / "humanoid.json").skeleton
    hand = humanoid.index["l_hand"]
    trace_spec = plot.PlotSpec(1024, 768, [("side", 90.0, 0.0)], trace=[hand], onion=1, title="humanoid.json")
    print("\nplots (humanoid, 1024x768), render (rasterising and text into the 8-bit image PNG stores) / "
          "computing the frames ten times:")
    cases = [("1,000-frame trace, smooth motion", smooth_values(humanoid, 1000), trace_spec),
             ("1,000-frame trace, a random pose each frame", random_values(humanoid, 1000) * 0.2, trace_spec),
             ("100-frame contact sheet", random_values(humanoid, 100) * 0.2,
              plot.PlotSpec(1024, 768, grid=True, title="humanoid.json"))]
    with tempfile.TemporaryDirectory() as tmp:
        for name, values, spec in cases:
            poses = fkcore.Poses(values)
            positions = fkcore.forward(humanoid, poses)[..., 3, :3]
            image = plot.render(humanoid, positions, spec)
            rounds = in_turn([lambda: plot.render(humanoid, positions, spec),
                              lambda: [fkcore.forward(humanoid, poses) for _ in range(10)],
                              lambda: plot.write_png(str(Path(tmp) / "p.png"), image)], repeats)
            render, compute, write = (statistics.median(r) for r in rounds)
            print(f"  {name}: render {render * 1e3:.1f} ms, computing ten times {compute * 1e3:.1f} ms "
                  f"(render {render / compute:.2f}x of that); PNG writing {write * 1e3:.1f} ms")
            report.add(f"`fk plot` humanoid 1024x768, {name}: render", spread(rounds[0], 1e3) + " ms",
                       "computing its frames ten times " + spread(rounds[1], 1e3) + " ms",
                       speedup(rounds[1], rounds[0]) + " its time", "well under" if "smooth" in name else "")
        # A command renders once: it also pays for rendering each glyph
        # from the font and for the disc stamps, which the loop above reuses.
        from fkcore import raster

        raster.clear_glyph_and_stamp_caches()
        start = time.perf_counter()
        plot.render(humanoid, positions, spec)
        print(f"  {name}, the first render in a process (no glyph or stamp cached yet): "
              f"{(time.perf_counter() - start) * 1e3:.1f} ms")


def _gif_by_openimageio(path: str, frames: list, fps: float) -> None:
    """The peer: OpenImageIO's own GIF writer (gif.h, a dithered palette
    per frame), as fk wrote GIFs before fkcore/gif.py."""
    import OpenImageIO as oiio

    h, w, channels = frames[0].shape
    spec = oiio.ImageSpec(w, h, channels, oiio.UINT8)
    spec.attribute("FramesPerSecond", oiio.TypeRational, [int(round(fps * 1000)), 1000])
    spec.attribute("oiio:Movie", 1)
    out = oiio.ImageOutput.create(path)
    assert out.open(path, [spec] * len(frames))
    for k, frame in enumerate(frames):
        if k:
            assert out.open(path, spec, "AppendSubimage")
        assert out.write_image(frame)
    assert out.close()


def bench_gif(repeats):
    """Writing an animated GIF of 20 frames of CesiumMan with its mesh at
    1024x768 (what fk plot --fps 10 --mesh draws), fk's encoder beside
    OpenImageIO's, the same rendered frames."""
    import contextlib
    import io
    import tempfile

    from fkcore import gif, images

    frames = []
    original = gif.encode

    def keep(pixels, delay):
        frames.extend(np.ascontiguousarray(p) for p in pixels)
        return b""

    gif.encode = keep          # looked up at each write, however fkcore.plot was imported
    try:
        from fk_cli.main import main as fk_main

        # (the frames are kept, not encoded: fk then says the file came out empty)
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()):
            path = ROOT / "samples" / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
            fk_main(["plot", str(path), "--fps", "10", "--mesh", "-o", str(Path(tmp) / "c.gif"), "-q"])
    finally:
        gif.encode = original
    assert len(frames) >= 20, len(frames)
    frames = frames[:20]
    with tempfile.TemporaryDirectory() as tmp:
        rounds = in_turn([lambda: images.write_frames(str(Path(tmp) / "ours.gif"), frames, fps=10),
                          lambda: _gif_by_openimageio(str(Path(tmp) / "theirs.gif"), frames, 10)], repeats)
        sizes = [(Path(tmp) / name).stat().st_size for name in ("ours.gif", "theirs.gif")]
    ours, theirs = rounds
    print(f"\nGIF of {len(frames)} CesiumMan frames, 1024x768: fk {spread(ours, 1e3, 0)} ms, "
          f"OpenImageIO {spread(theirs, 1e3, 0)} ms; fk {speedup(ours, theirs)} as fast; "
          f"{sizes[0]:,} bytes against {sizes[1]:,}")
    report.add(f"`fk plot --mesh -o x.gif`: writing {len(frames)} CesiumMan frames at 1024x768",
               spread(ours, 1e3, 0) + " ms", "OpenImageIO's GIF writer " + spread(theirs, 1e3, 0) + " ms",
               speedup(ours, theirs), "")


def silhouette_triangles():
    """The triangles (T, 3, 2) in pixels, their shades (T, 3) and the image
    size that ``fk plot CesiumMan.glb --mesh`` draws (its first frame,
    1024x768), recorded from the command itself."""
    import tempfile

    from fk_cli.main import main as fk_main
    from fkcore import raster
    from fkcore.plot import canvas as plot_canvas

    recorded = []

    class Recorder(raster.Canvas):
        def triangles(self, points, shades):
            recorded.append((np.array(points, dtype=np.float64), np.array(shades, dtype=np.float32), (self.w, self.h)))
            super().triangles(points, shades)

    original = plot_canvas.Canvas
    plot_canvas.Canvas = Recorder
    try:
        with tempfile.TemporaryDirectory() as tmp:
            path = ROOT / "samples" / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
            assert fk_main(["plot", str(path), "--mesh", "-o", str(Path(tmp) / "s.png"), "-q"]) == 0
    finally:
        plot_canvas.Canvas = original
    [found] = recorded
    return found


def bench_silhouette(repeats):
    """CesiumMan's silhouette as fk plot --mesh draws it: fk's triangle fill
    (a canvas made, the triangles' coverage and colour at 3x3 samples a
    pixel, blended in) beside skia-python on a Surface of the same size
    filling the same triangles anti-aliased, timed in turn: as one Path
    built from the arrays (Path.Make) and filled, the same Path built
    beforehand (Skia's fill alone), and each triangle a Path of its own
    shade in fk's order (the image fk makes)."""
    from fkcore import raster

    try:
        import skia
    except ImportError:
        print("\nmesh silhouette: not measured (pip install skia-python)")
        return
    points, shades, (w, h) = silhouette_triangles()
    verbs = [int(skia.Path.kMove_Verb), int(skia.Path.kLine_Verb), int(skia.Path.kLine_Verb),
             int(skia.Path.kClose_Verb)] * len(points)

    def one_path():
        corners = [skia.Point(x, y) for x, y in points.reshape(-1, 2).tolist()]
        return skia.Path.Make(corners, verbs, [], skia.PathFillType.kWinding)

    def skia_fill(path):
        surface = skia.Surface(w, h)
        canvas = surface.getCanvas()
        canvas.clear(skia.ColorWHITE)
        canvas.drawPath(path, skia.Paint(AntiAlias=True, Color=skia.ColorSetRGB(110, 125, 150)))

    def skia_each():
        surface = skia.Surface(w, h)
        canvas = surface.getCanvas()
        canvas.clear(skia.ColorWHITE)
        paint = skia.Paint(AntiAlias=True)
        for (a, b, c), shade in zip(points.tolist(), shades.tolist()):
            paint.setColor4f(skia.Color4f(*shade, 1.0))
            canvas.drawPath(skia.Path.Polygon([skia.Point(*a), skia.Point(*b), skia.Point(*c)], True), paint)

    def fk_fill():
        raster.Canvas(w, h, (1.0, 1.0, 1.0), False).triangles(points, shades)

    built = one_path()
    ours, building, filling, each = in_turn(
        [fk_fill, lambda: skia_fill(one_path()), lambda: skia_fill(built), skia_each], repeats)
    print(f"\nmesh silhouette: CesiumMan, {len(points):,} triangles at {w}x{h}, ms, median (min-max) of "
          f"{repeats} rounds timed in turn:")
    print(f"  fk's triangle fill                      {spread(ours, 1e3)}")
    for label, theirs in (("skia, one Path built and filled", building), ("skia, one Path built before, filled", filling),
                          ("skia, a Path per triangle, its shade", each)):
        print(f"  {label:<39} {spread(theirs, 1e3)}: fk takes {speedup(theirs, ours)} its time")
    report.add(f"mesh silhouette, CesiumMan, {len(points):,} triangles at {w}x{h}", spread(ours, 1e3) + " ms",
               "skia-python, one Path built and filled " + spread(building, 1e3) + " ms",
               speedup(building, ours) + " its time", "within 2x its time (aim: par)")
    report.add("... against Skia's fill alone", "", "the Path built before " + spread(filling, 1e3) + " ms",
               speedup(filling, ours) + " its time", "")


def sample_batch(folder: Path, n: int):
    """``n`` copies of the JSON samples in ``folder``: the files, a list file
    of all but the first (for --from-list), and an empty output folder."""
    sources = [ROOT / "samples" / name / f"{name}.json" for name in ("arm4", "planar2", "humanoid")]
    files = []
    for i in range(n):
        path = folder / f"h{i:03d}.json"
        path.write_bytes(sources[i % 3].read_bytes())
        files.append(str(path))
    listing = folder / "list.txt"
    listing.write_text("\n".join(files[1:]))
    out = folder / "out"
    out.mkdir()
    return files, listing, out


def bench_batch_and_stream(repeats):
    """200 sample files through fk pose with --jobs 1 and 2 (files/s), and
    frames/s streamed through stdin and stdout on the humanoid."""
    import tempfile

    env = as_installed()
    fk = [sys.executable, "-m", "fk_cli.main"]
    with tempfile.TemporaryDirectory() as tmp:
        files, listing, out = sample_batch(Path(tmp), 200)
        cmds = [fk + ["pose", files[0], "--from-list", str(listing), "-o", str(out), "-q", "--jobs", str(jobs)]
                for jobs in (1, 2)]
        jobs_times = in_turn([lambda cmd=cmd: subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT, env=env)
                              for cmd in cmds], max(1, repeats // 2))
        rates = {jobs: 200 / statistics.median(t) for jobs, t in zip((1, 2), jobs_times)}
        report.add("batch: 200 sample files through `fk pose`, --jobs 2", per_second(jobs_times[1], 200, 1, 0)
                   + " files/s", "--jobs 1 " + per_second(jobs_times[0], 200, 1, 0) + " files/s",
                   speedup(jobs_times[1], jobs_times[0]), "")
        humanoid = str(ROOT / "samples" / "humanoid" / "humanoid.json")
        n = 100_000
        stream = ("l_knee,r_elbow\n" + "".join(f"{i % 150},{(i * 7) % 150}\n" for i in range(n))).encode()
        stream_times = in_turn([lambda: subprocess.run(fk + ["pose", humanoid, "-a", "-"], input=stream,
                                                       capture_output=True, check=True, cwd=ROOT, env=env)], 3)[0]
        t = statistics.median(stream_times)
        report.add(f"streaming `-a -`, {n:,} humanoid frames through stdin and stdout",
                   per_second(stream_times, n, 1, 0) + " frames/s", "", "", "")
    print(f"\nbatch: 200 files through fk pose: --jobs 1 {rates[1]:.0f} files/s, --jobs 2 {rates[2]:.0f} files/s "
          f"({rates[2] / rates[1]:.2f}x)")
    print(f"streaming: {n:,} humanoid frames through stdin and stdout: {n / t:,.0f} frames/s "
          f"({n * 24 / t / 1e6:.2f} M rows/s)")


def bench_dask(repeats):
    """400 sample files through fk pose on a local Dask cluster of 2 workers
    (--executor dask --jobs 2) against --jobs 2: files/s, the cluster's
    start-up (a one-file run) and the cost per task beyond a local worker's
    (each side's time per file after its one-file run)."""
    import tempfile

    try:
        import distributed  # noqa: F401
    except ImportError:
        print("\ndask batches: not measured (pip install 'fkstack[dask]')")
        return
    env = as_installed(drop=("DASK_SCHEDULER_ADDRESS",))
    fk = [sys.executable, "-m", "fk_cli.main"]
    n = 400
    with tempfile.TemporaryDirectory() as tmp:
        files, listing, out = sample_batch(Path(tmp), n)
        times = {}
        for executor in ("local", "dask"):
            for count in (1, n):
                more = ["--from-list", str(listing)] if count > 1 else []
                cmd = fk + ["pose", files[0], *more, "-o", f"{out}/", "-q", "--jobs", "2", "--executor", executor]
                times[executor, count] = median_time(
                    lambda: subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT, env=env),
                    max(1, repeats // 3))
    local, dask = n / times["local", n], n / times["dask", n]
    report.add(f"batch: {n} files on a local Dask cluster of 2 workers", f"{dask:.0f} files/s",
               f"--jobs 2 {local:.0f} files/s", f"{dask / local:.2f}x", "")
    per_local = (times["local", n] - times["local", 1]) / (n - 1)
    per_dask = (times["dask", n] - times["dask", 1]) / (n - 1)
    print(f"\ndask batches: {n} files through fk pose, 2 workers: --jobs 2 {local:.0f} files/s, "
          f"--executor dask (local cluster) {dask:.0f} files/s ({dask / local:.2f}x)")
    print(f"  local cluster start-up and shut-down {times['dask', 1] - times['local', 1]:.2f} s more than "
          f"--jobs 2's; per file {per_dask * 1e3:.2f} ms against {per_local * 1e3:.2f} ms "
          f"(overhead per task {(per_dask - per_local) * 1e3:.2f} ms over 2 workers, "
          f"{2 * (per_dask - per_local) * 1e3:.2f} ms of a worker's time)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer frames and repeats")
    parser.add_argument("--against", metavar="REV",
                        help="also time fk pose CSV -> CSV with this git revision's fkcore (before/after)")
    parser.add_argument("--kinematics", action="store_true", help="only the forward-kinematics figures")
    parser.add_argument("--readme", action="store_true",
                        help="write the run's table into README.md's performance table (between its markers)")
    args = parser.parse_args()
    big = 10_000 if args.quick else 100_000
    repeats = 3 if args.quick else 7
    arm4 = fkcore.load(ROOT / "samples" / "arm4" / "arm4.json").skeleton
    humanoid = fkcore.load(ROOT / "samples" / "humanoid" / "humanoid.json").skeleton
    axis100 = axis_tree(100)
    trees = [("arm4", arm4), ("humanoid", humanoid), ("ypr-24", generated_tree(24)),
             ("ypr-100", generated_tree(100)), ("axis-100", axis100)]
    bench_forward(trees, [1, 1000, big], repeats)
    bench_one_pose([("humanoid", humanoid), ("ypr-100", trees[3][1]), ("axis-100", axis100)], rounds=repeats,
                   calls=200 if args.quick else 1000)
    bench_many_frames_peers([("humanoid", humanoid), ("axis-100", axis100)], big // 10 if args.quick else big // 5,
                            repeats)
    if args.kinematics:
        return
    # From here on fk's commands' paths, as the fk command runs them (and
    # the processes started inherit it).
    os.environ["NUMPY_MADVISE_HUGEPAGE"] = "0"
    np._core.multiarray._set_madvise_hugepage(False)
    bench_table(generated_tree(24), big, repeats)
    bench_pose_tables(big, repeats, args.against)
    bench_gltf(repeats)
    bench_usd(repeats)
    bench_usd_skinning(3 if args.quick else 5, quick=args.quick)
    bench_plot(repeats)
    bench_silhouette(repeats * 3)
    bench_gif(repeats)
    bench_batch_and_stream(repeats)
    bench_dask(repeats)
    bench_cli(repeats * 2)
    header = (f"One run of `bench/bench.py{' --quick' if args.quick else ''}` on {os.cpu_count()} cores; "
              f"each figure a median (min-max) over the rounds, fk and its peer timed in turn in each round.")
    print("\n" + report.table(header))
    if args.readme:
        report.write_readme(ROOT / "README.md", header)


if __name__ == "__main__":
    main()
