"""fk plot: views, pixels where the joints are, determinism, golden images."""

import math

import numpy as np
import pytest

import fkcore
from fkcore import plot, raster
from fkcore.plot import labels, layout, marks
from tests.conftest import ACTUAL, SAMPLES, run_fk, run_fk_subprocess

GOLDEN = {
    "arm4": (["samples/arm4/arm4.json", "-a", "samples/arm4/arm4.angles.csv", "--view", "side",
              "--trace", "tip2,tip3", "--size", "480x360"], SAMPLES / "arm4" / "arm4.plot.png"),
    "planar2": (["samples/planar2/planar2.json", "-a", "samples/planar2/planar2.angles.json", "--grid",
                 "--size", "480x360"], SAMPLES / "planar2" / "planar2.plot.png"),
    "humanoid": (["samples/humanoid/humanoid.json", "--set", "l_shoulder=0,0,-45", "--view", "front,side,top",
                  "--size", "640x360"], SAMPLES / "humanoid" / "humanoid.plot.png"),
}
# Golden comparison, named once: a pixel fails above 2/255 in any channel;
# at most 0.5 % of pixels may fail (text rasterisation may move by a pixel
# between font library builds).
FAIL_THRESHOLD, FAIL_FRACTION = 2.0 / 255, 0.005


def read(path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    return buf.spec(), buf.get_pixels(oiio.FLOAT)


def test_cameras_look_where_their_names_say():
    right, up, toward = plot.camera(0, 0, "y")
    np.testing.assert_allclose([right, up, toward], np.eye(3), atol=1e-12)           # front: X right, Y up
    right, up, toward = plot.camera(90, 0, "y")
    np.testing.assert_allclose([right, up, toward], [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-12)
    right, up, toward = plot.camera(0, 90, "y")
    np.testing.assert_allclose([right, up, toward], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    right, up, toward = plot.camera(0, 0, "z")                                       # Z up: camera on -Y
    np.testing.assert_allclose([right, up, toward], [[1, 0, 0], [0, 0, 1], [0, -1, 0]], atol=1e-12)
    assert [v[0] for v in plot.parse_views("front,side,top,iso,30,15", "y")] == \
        ["front", "side", "top", "iso", "az 30 el 15"]


def test_image_size_mode_and_transparency(tmp_path):
    out = tmp_path / "a.png"
    assert run_fk_subprocess("plot", SAMPLES / "arm4" / "arm4.json", "--size", "320x200", "-o", out, "-q").returncode == 0
    spec, pixels = read(out)
    assert (spec.width, spec.height, spec.nchannels) == (320, 200, 3)
    assert run_fk("plot", SAMPLES / "arm4" / "arm4.json", "--size", "320x200", "--transparent", "-o", out,
                  "-q").returncode == 0
    spec, pixels = read(out)
    assert spec.nchannels == 4 and pixels[100, 5, 3] == 0.0 and pixels.max() > 0


def test_joints_are_drawn_where_they_project_and_the_background_elsewhere(tmp_path):
    scene = fkcore.load(SAMPLES / "humanoid" / "humanoid.json")
    positions = fkcore.forward(scene.skeleton)[..., 3, :3]
    spec = plot.PlotSpec(400, 300, [("front", 0.0, 0.0)], "y")
    image = plot.render(scene.skeleton, positions, spec)
    scale, cx, cy, _ = layout.fit(positions, [0], spec, 0.0, 0.0, 400, 300)
    # front view, Y up: image x follows X, image y falls as Y rises
    px = 200 + (positions[0, :, 0] - cx) * scale
    py = 17 + 150 - (positions[0, :, 1] - cy) * scale
    for j, (x, y) in enumerate(zip(px, py)):
        x, y = int(round(x)), int(round(y))
        window = image[y - 3:y + 4, x - 3:x + 4, :3]
        assert window.max(axis=2).min() < 150, scene.skeleton.names[j]   # a dot or ring, not white
    assert image.dtype == np.uint8 and image.shape == (300, 400, 3)
    assert np.all(image[5:15, 380:395] == 255)                          # a corner stays background
    assert np.all(image[150, 380:395] == 255)


def test_same_input_same_bytes(tmp_path):
    args = GOLDEN["humanoid"][0]
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert run_fk("plot", *args, "-o", a, "-q").returncode == 0
    assert run_fk("plot", *args, "-o", b, "-q").returncode == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("name", GOLDEN)
def test_plots_match_their_golden_images(tmp_path, name):
    import OpenImageIO as oiio

    args, golden = GOLDEN[name]
    out = tmp_path / golden.name
    r = run_fk("plot", *args, "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    result = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(out)), oiio.ImageBuf(str(golden)), FAIL_THRESHOLD, 1.0)
    total = oiio.ImageBuf(str(golden)).spec().image_pixels()
    if result.nfail > FAIL_FRACTION * total:
        ACTUAL.mkdir(parents=True, exist_ok=True)
        (ACTUAL / golden.name).write_bytes(out.read_bytes())
        raise AssertionError(f"{golden.name}: {result.nfail} of {total} pixels differ; actual image in "
                             f"{ACTUAL / golden.name} (samples/regenerate.sh rewrites the goldens)")


def test_trace_draws_the_end_effector_path(tmp_path):
    scene = fkcore.load(SAMPLES / "arm4" / "arm4.json")
    n = 60
    values = np.zeros((n, scene.skeleton.n_values))
    values[:, 0] = np.linspace(0, math.pi, n)                       # link0 sweeps half a turn
    positions = fkcore.forward(scene.skeleton, fkcore.Poses(values))[..., 3, :3]
    tip = scene.skeleton.index["tip2"]
    with_trace = plot.render(scene.skeleton, positions, plot.PlotSpec(300, 300, [("side", 90.0, 0.0)], trace=[tip],
                                                                      onion=1))
    without = plot.render(scene.skeleton, positions, plot.PlotSpec(300, 300, [("side", 90.0, 0.0)], onion=1))
    changed = np.abs(with_trace.astype(int) - without).sum(axis=2) > 25
    assert changed.sum() > 300      # a long curve was added


def test_labels_keep_off_the_traced_paths_as_off_the_bones(monkeypatch):
    scene = fkcore.load(SAMPLES / "arm4" / "arm4.json")
    sk, n = scene.skeleton, 60
    values = np.zeros((n, sk.n_values))
    values[:, 0] = np.linspace(0, math.pi, n)
    positions = fkcore.forward(sk, fkcore.Poses(values))[..., 3, :3]
    seen = []
    real = marks.label_spots
    monkeypatch.setattr(marks, "label_spots", lambda points, names, width, size, bones:
                        seen.append(len(bones[0])) or real(points, names, width, size, bones))
    tips = [sk.index["tip2"], sk.index["tip3"]]
    plot.render(sk, positions, plot.PlotSpec(300, 300, [("side", 90.0, 0.0)], trace=tips, labels=True, onion=3))
    # the last frame's labels, once: its bones and each path's 59 steps
    assert seen == [int((sk.parents >= 0).sum()) + 2 * (n - 1)]


@pytest.mark.parametrize("args, message", [
    (["--size", "10x10"], "between 16 and 8192"),
    (["--size", "big"], "expected WIDTHxHEIGHT"),
    (["--view", "sideways"], "unknown view 'sideways'"),
    (["--trace", "tip9"], "unknown joint 'tip9'"),
    (["--background", "2,0,0"], "expected R,G,B between 0 and 1"),
])
def test_bad_options(tmp_path, args, message):
    out = tmp_path / "x.png"
    r = run_fk("plot", SAMPLES / "arm4" / "arm4.json", *args, "-o", out)
    assert r.returncode == 2 and message.encode() in r.stderr and not out.exists()
    r = run_fk("plot", SAMPLES / "arm4" / "arm4.json", "-o", tmp_path / "x.jpg")
    assert r.returncode == 2 and b"cannot write '.jpg' (fk plot writes: png, gif)" in r.stderr


def test_mesh_silhouette_sits_behind_the_skeleton(tmp_path):
    cesium = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    plain, meshed = tmp_path / "a.png", tmp_path / "b.png"
    assert run_fk("plot", cesium, "--time", "0.5", "--size", "400x300", "-o", plain, "-q").returncode == 0
    assert run_fk("plot", cesium, "--time", "0.5", "--size", "400x300", "--mesh", "-o", meshed, "-q").returncode == 0
    _, a = read(plain)
    _, b = read(meshed)
    def mesh_coloured(px):                       # the silhouette's blue-grey shades
        return ((px[..., 2] > px[..., 0] + 0.05) & (px[..., 2] > 0.5) & (px[..., 2] < 0.95)).sum()

    assert mesh_coloured(b) > 0.05 * b.shape[0] * b.shape[1]
    assert mesh_coloured(b) > 10 * mesh_coloured(a)


def test_gif_holds_one_frame_per_pose(tmp_path):
    import OpenImageIO as oiio

    out = tmp_path / "h.gif"
    r = run_fk("plot", SAMPLES / "humanoid" / "humanoid.json", "-a", SAMPLES / "humanoid" / "humanoid.angles.json",
               "--size", "200x150", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    image = oiio.ImageInput.open(str(out))
    count = 0
    while image.seek_subimage(count, 0):
        assert (image.spec().width, image.spec().height) == (200, 150)
        count += 1
    assert count == 4


def gif_delays(path):
    """Each frame's delay in hundredths of a second, from the GIF's Graphic
    Control Extension blocks (read as bytes: what a browser plays)."""
    raw, delays, k = path.read_bytes(), [], 0
    while (k := raw.find(b"\x21\xf9\x04", k)) >= 0:
        delays.append(int.from_bytes(raw[k + 4:k + 6], "little"))
        k += 8
    return delays


@pytest.mark.parametrize("args, delay", [
    (["samples/gltf/CesiumMan/glTF-Binary/CesiumMan.glb", "--fps", "25"], 4),      # sampled at 25: real time
    (["samples/gltf/CesiumMan/glTF-Binary/CesiumMan.glb", "--frames", "0:1:0.5"], 50),
    (["samples/humanoid/humanoid.json", "-a", "samples/humanoid/humanoid.angles.json"], 10),   # no times: 10/s
    (["samples/humanoid/humanoid.json", "-a", "samples/humanoid/humanoid.angles.json", "--gif-fps", "50"], 2),
])
def test_gifs_play_an_animation_in_real_time(tmp_path, args, delay):
    out = tmp_path / "a.gif"
    r = run_fk("plot", *args, "--size", "120x90", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    delays = gif_delays(out)
    assert len(delays) > 1 and set(delays) == {delay}


@pytest.mark.parametrize("times", [np.arange(9) * 0.25, 1 / 24 + np.arange(99) * 0.02, np.arange(30) / 30,
                                   np.array([1.0, 2.0, 3.0]), np.array([5.0])])
def test_contact_sheet_times_are_short_distinct_and_close(times):
    from fk_cli.plot import _time_labels

    labels = _time_labels(times, compact=True)
    values = np.array([float(label.removeprefix("t = ")) for label in labels])
    step = np.diff(times).min() if len(times) > 1 else 1.0
    assert len(set(labels)) == len(labels)
    assert np.abs(values - times).max() <= step / 10 + 1e-12
    assert max(len(label) for label in labels) <= len("t = 0.000")


@pytest.mark.parametrize("times", [np.arange(32) / 30, np.array([0.0, 0.1333, 0.3, 1.0333]), np.array([0.0416667]),
                                   np.array([-0.5, 2.0, 12345.678]), np.array([3.0, 4.0])])
def test_onion_times_are_one_column_of_decimals_each_to_six_digits(times):
    from fk_cli.plot import _time_labels

    labels = [label.removeprefix("t = ") for label in _time_labels(times, compact=False)]
    # as many decimals in each (a legend's column reads down), none lost against six significant digits
    assert len({len(label.partition(".")[2]) for label in labels}) == 1
    assert all(abs(float(label) - t) <= abs(float(f"{t:g}") - t) for label, t in zip(labels, times))
    assert min(len(label.partition(".")[2]) for label in labels) == max(
        len(f"{t:g}".partition(".")[2]) for t in times)


def test_contact_sheet_draws_each_frames_mesh(tmp_path):
    cesium = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    out = tmp_path / "sheet.png"
    r = run_fk("plot", cesium, "--fps", "2", "--grid", "--mesh", "--size", "400x300", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    _, px = read(out)
    mesh = (px[..., 2] > px[..., 0] + 0.05) & (px[..., 2] > 0.5) & (px[..., 2] < 0.95)
    # the silhouette's blue-grey in every panel of the 2 x 3 sheet (5 frames)
    rows, cols = np.array_split(np.arange(300), [26, 139, 252])[1:3], np.array_split(np.arange(400), 3)
    for row in rows:
        for col in cols:
            if row is rows[1] and col is cols[2]:
                continue                       # the empty sixth cell
            assert mesh[np.ix_(row, col)].sum() > 100


def test_a_label_is_not_placed_across_a_long_bone():
    # a long vertical bone just right of a joint, where its label would go first: the bone's
    # length inside each spot counts, not a few points along it (which it ran between)
    joint = np.array([[100.0, 100.0]])
    a, b = np.array([[112.0, 0.0]]), np.array([[112.0, 200.0]])
    (x, y), = labels.label_spots(joint, ["chest"], 2.0, (400, 300), (a, b))
    w = raster.text_width("chest", labels.LABEL_SIZE)
    assert not (x - 1 <= 112 <= x + w + 1), (x, y)
    assert labels.lengths_inside(np.array([[x, y - 9, x + w, y + 3]]), a, b).sum() == 0


def test_joint_labels_sit_beside_their_joints_without_running_together():
    # The humanoid from the front has mirrored limbs side by side (r_hip and
    # l_hip a few pixels apart): labels at one fixed offset would overlap.
    scene = fkcore.load(SAMPLES / "humanoid" / "humanoid.json")
    skeleton = scene.skeleton
    positions = fkcore.forward(skeleton)[..., 3, :3]
    spec = plot.PlotSpec(480, 360, [("front", 0.0, 0.0)], labels=True)
    scale, cx, cy, _ = layout.fit(positions, [0], spec, 0.0, 0.0, 480, 360)
    px = np.stack([240 + (positions[0, :, 0] - cx) * scale, 17 + 180 - (positions[0, :, 1] - cy) * scale], -1)
    width = layout.stroke_width(480, 360)
    bones = px[skeleton.parents[skeleton.parents >= 0]], px[skeleton.parents >= 0]
    spots = labels.label_spots(px, skeleton.names, width, (480, 360), bones)
    ascent, descent = labels.LABEL_SIZE * 0.75, labels.LABEL_SIZE * 0.25
    boxes = np.array([[x, y - ascent, x + raster.text_width(n, labels.LABEL_SIZE), y + descent]
                      for (x, y), n in zip(spots, skeleton.names)])
    shared = labels.overlap_areas(boxes, boxes)
    np.fill_diagonal(shared, 0)
    assert shared.max() == 0                                          # no two labels overlap
    # each label touches a square of a few stroke widths around its joint
    near = labels.overlap_areas(np.column_stack([px - 4 * width, px + 4 * width]), boxes).diagonal()
    assert (near > 0).all()
    assert ((boxes[:, :2] >= 0) & (boxes[:, 2:] <= [480, 360])).all()
    # and they are drawn: dark text pixels beside the joints, none without --labels
    with_labels = plot.render(skeleton, positions, spec)
    without = plot.render(skeleton, positions, plot.PlotSpec(480, 360, [("front", 0.0, 0.0)]))
    for (x0, y0, x1, y1) in boxes.astype(int):
        region = (slice(max(y0, 0), y1 + 1), slice(max(x0, 0), x1 + 1))
        assert (with_labels[region].astype(int) - without[region]).min() < -100


def test_joints_on_one_spot_share_a_label():
    # from the side, left and right limbs project onto each other
    points = np.array([[10.0, 10.0], [10.5, 10.2], [40.0, 10.0], [40.0, 10.0], [40.2, 9.9], [40.1, 10.0]])
    firsts, captions = labels.coincident_groups(points, ["l_hip", "r_hip", "a", "b", "c", "d"], 2.0)
    assert firsts == [0, 2] and captions == ["l_hip, r_hip", "a, b, c, d"]      # each joint named
    many = np.zeros((7, 2))
    notes = []
    firsts, captions = labels.coincident_groups(many, list("abcdefg"), 2.0, notes)
    assert captions == ["a +6 [1]"] and notes == ["[1] a, b, c, d, e, f, g"]


@pytest.mark.parametrize("az, el", [(0, 0), (90, 0), (0, 90), (45, 30), (-90, 0), (180, -60), (270, 89)])
def test_the_axis_gizmo_keeps_its_labels_inside_the_image(az, el):
    class Strokes:
        def segments(self, a, b, width, color):
            self.ends = getattr(self, "ends", []) + [b[0]]

    spec = plot.PlotSpec(320, 200)
    for origin in ((34, 200 - 18), (34, 200 - 34)):                 # a contact sheet's and a panel's
        texts, strokes = [], Strokes()
        marks.gizmo(strokes, texts, spec, az, el, origin)
        assert len(texts) == 3
        for x, y, name, size, _ in texts:
            # (3 pixels clear of the edges: a label against the edge reads as cut off)
            assert 3 <= x and x + raster.text_width(name, size) <= 317 and y - 9 >= 2 and y <= 197, (name, x, y)
        for x, y in getattr(strokes, "ends", []):
            assert 0 <= x <= 320 and 0 <= y <= 200


@pytest.mark.parametrize("az, el", [(0, 0), (90, 0), (0, 90), (180, 0), (0, -90)])
def test_an_axis_seen_end_on_is_labelled_clear_of_the_corner_the_others_leave(az, el):
    class Strokes:
        def segments(self, a, b, width, color):
            self.lines = getattr(self, "lines", []) + [(a[0], b[0])]

    spec, origin = plot.PlotSpec(320, 200), np.array([60.0, 140.0])
    texts, strokes = [], Strokes()
    marks.gizmo(strokes, texts, spec, az, el, origin)
    assert len(strokes.lines) == 2                      # front, side, top: one axis points at the viewer
    right, up, _ = layout.camera(az, el, spec.up)
    end_on = next(k for k in range(3) if abs(right[k]) < 0.1 and abs(up[k]) < 0.1)
    x, y, name, size, _ = texts[end_on]                 # (labels in axis order: x, y, z)
    box = (x - 1, y - 9, x + raster.text_width(name, size) + 1, y + 1)
    # no point of either axis's first 8 pixels, the corner itself included, inside the label's box
    for a, b in strokes.lines:
        for f in np.linspace(0, 8 / np.linalg.norm(b - a), 9):
            px, py = a + f * (b - a)
            assert not (box[0] <= px <= box[2] and box[1] <= py <= box[3]), (name, (x, y), (px, py))


def _ink_box(pixels, top=50):
    """The bounding box (w, h) of the figure's ink below the captions: pixels
    clearly off the white background."""
    pixels = np.array(pixels[..., :3])
    h, w = pixels.shape[:2]
    pixels[h - 80:, :70] = pixels[h - 40:, w - 150:] = 1.0      # the gizmo and the scale bar
    pixels[:, w - 80:] = 1.0                                       # the onion skin's legend
    ink = pixels[top:].min(axis=2) < 0.8
    ys, xs = np.nonzero(ink)
    return xs.max() - xs.min() + 1, ys.max() - ys.min() + 1


def test_the_default_view_shows_a_planar_motion_face_on(tmp_path):
    # arm4's angle set moves in the Y-Z plane: from the front it is a vertical line
    out = tmp_path / "a.png"
    r = run_fk("plot", SAMPLES / "arm4" / "arm4.json", "-a", SAMPLES / "arm4" / "arm4.angles.csv",
               "--size", "480x360", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    _, px = read(out)
    w, h = _ink_box(px)
    assert w > 0.3 * 480 and h > 0.3 * 360 and w * h > 0.15 * 480 * 360
    front = tmp_path / "f.png"
    assert run_fk("plot", SAMPLES / "arm4" / "arm4.json", "-a", SAMPLES / "arm4" / "arm4.angles.csv",
                  "--view", "front", "--size", "480x360", "-o", front, "-q").returncode == 0
    _, fx = read(front)
    assert _ink_box(fx)[0] < 0.05 * 480   # the edge-on line it replaces


@pytest.mark.parametrize("hierarchy, angles, expected", [
    ("arm4/arm4.json", "arm4/arm4.angles.csv", "side (auto)"),
    ("arm4/arm4.json", None, "side (auto)"),                 # a straight arm: seen side on, not end on
    ("humanoid/humanoid.json", "humanoid/humanoid.angles.json", "front (auto)"),
    ("humanoid/humanoid.json", None, "front (auto)"),
    ("planar2/planar2.json", "planar2/planar2.angles.json", "front (auto)"),
    ("gltf/CesiumMan/glTF-Binary/CesiumMan.glb", None, "front (auto)"),
])
def test_the_automatic_view_is_named_and_a_figure_stays_front_on(hierarchy, angles, expected):
    scene = fkcore.load(SAMPLES / hierarchy)
    poses = fkcore.read_angles(SAMPLES / angles, scene.skeleton) if angles else None
    positions = fkcore.forward(scene.skeleton, poses)[..., 3, :3]
    assert plot.auto_view(positions, scene.up_axis)[0] == expected


def test_the_automatic_view_of_a_tilted_plane_is_along_its_normal():
    rng = np.random.default_rng(1)
    u, v = np.array([1.0, 1.0, 0.0]) / math.sqrt(2), np.array([0.0, 0.0, 1.0])
    points = (rng.normal(size=(50, 1)) * u + rng.normal(size=(50, 1)) * v)[None]
    label, az, el = plot.auto_view(points, "y")
    toward = plot.camera(az, el, "y")[2]
    assert abs(toward @ np.cross(u, v)) > 0.99 and label == f"az {az:g} el {el:g} (auto)"


def test_cesium_man_draws_no_bone_to_a_node_that_is_not_a_joint(tmp_path):
    cesium = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    scene = fkcore.load(cesium)
    skeleton = scene.skeleton
    from fkcore.formats import of

    bones = of(scene).bone_joints(scene)
    placing = {"Z_UP", "Armature", "Cesium_Man"}           # the scene root, the armature, the mesh's node
    assert {skeleton.names[j] for j in set(range(skeleton.n_joints)) - bones} == placing
    assert of(fkcore.load(SAMPLES / "arm4" / "arm4.json")).bone_joints(None) is None   # JSON: every joint
    figure = plot.Figure(skeleton, bones)
    assert placing.isdisjoint(figure.names) and figure.names[int(np.flatnonzero(figure.parents < 0)[0])] == \
        "Skeleton_torso_joint_1"
    # in the picture: nothing along the old "third leg" from the pelvis down to the scene's origin
    out = tmp_path / "c.png"
    assert run_fk("plot", cesium, "--time", "0.5", "--size", "400x300", "--view", "front", "-o", out,
                  "-q").returncode == 0
    _, px = read(out)
    from fkcore.sampling import animation_poses

    world = fkcore.forward(skeleton, animation_poses(scene, None, [0.5], None))[..., 3, :3]
    shown = figure.positions(world)
    spec = plot.PlotSpec(400, 300, [("front", 0.0, 0.0)], "y")
    scale, cx, cy, _ = layout.fit(shown, [0], spec, 0.0, 0.0, 400, 300)
    view = layout.View(plot.camera(0, 0, "y"), (scale, cx, cy), 200, 17 + 150)
    pelvis, origin = view.pixels(world[0, skeleton.index["Skeleton_torso_joint_1"]]), view.pixels(np.zeros(3))
    for t in np.linspace(0.3, 0.9, 7):
        x, y = (pelvis + (origin - pelvis) * t).round().astype(int)
        if 0 <= y < 300:
            assert px[y - 1:y + 2, x - 1:x + 2, :3].min() > 0.9, t


def test_onion_skins_and_traces_have_a_legend():
    from fkcore.plot import canvas

    scene = fkcore.load(SAMPLES / "arm4" / "arm4.json")
    sk = scene.skeleton
    positions = fkcore.forward(sk, fkcore.read_angles(SAMPLES / "arm4" / "arm4.angles.csv", sk))[..., 3, :3]
    tips = [sk.index["tip2"], sk.index["tip3"]]
    labels = [f"frame {f}" for f in range(6)]
    styles = marks.trace_styles(sk, tips)
    entries = canvas._legend_entries(sk, plot.PlotSpec(480, 360, trace=tips), range(6), labels, styles, 480, 360)
    assert [e[0] for e in entries] == labels + ["tip2", "tip3"]
    assert [e[2] for e in entries[:6]] == sorted(e[2] for e in entries[:6]) and entries[5][2] == 1.0
    # each in its chain's colour; two of one chain (link2, tip2) get two markers
    assert [c for c, _ in styles] == [tuple(marks.chain_colors(sk)[j]) for j in tips]
    (a, ma), (b, mb) = marks.trace_styles(sk, [sk.index["link2"], sk.index["tip2"]])
    assert a == b and ma != mb
    views = [("side", 90.0, 0.0)]

    def legend_ink(spec, frames=None):
        image = plot.render(sk, positions if frames is None else positions[frames], spec)
        return (image[40:160, 480 - 90:, :3].min(axis=2) < 120).sum()     # the top right corner

    onion = legend_ink(plot.PlotSpec(480, 360, views))
    traced = legend_ink(plot.PlotSpec(480, 360, views, trace=tips, onion=1))
    neither = legend_ink(plot.PlotSpec(480, 360, views, onion=1))
    assert onion > 150 and traced > 60 and neither == 0
    # a legend that cannot fit beside the figure is left out, not cut off
    assert canvas._legend_entries(sk, plot.PlotSpec(120, 90, trace=tips), range(6), labels, styles, 120, 90) == []


@pytest.mark.parametrize("unit, length, text", [("unit", 2, "units"), ("unit", 1, "unit"), ("unit", 0.5, "units"),
                                                ("m", 2, "m"), ("cm", 5, "cm"), ("inch", 2, "inches"),
                                                ("foot", 2, "feet"), ("units", 2, "units")])
def test_the_scale_bar_says_units_in_the_plural(unit, length, text):
    assert marks.unit_name(unit, length) == text


def test_no_text_is_cut_off_at_the_image_edge():
    from fkcore.plot.canvas import inside

    for item in [(-30, 5, "a long caption", 13, marks.DARK), (300, 400, "r_shoulder, r_elbow", 11, marks.DARK),
                 (0, 20, "x" * 200, 11, marks.DARK)]:
        x, y, string, size, _ = inside(item, 320, 200)
        assert 2 <= x and x + raster.text_width(string, size) <= 318 and y - size * 0.75 >= 2 and y <= 198
    # the humanoid's side view with labels: shared labels name their joints, a footnote lists a crowd
    scene = fkcore.load(SAMPLES / "humanoid" / "humanoid.json")
    positions = fkcore.forward(scene.skeleton)[..., 3, :3]
    texts = []

    class Recorder(raster.Canvas):
        def texts(self, items):
            texts.extend(items)
            super().texts(items)

    from fkcore.plot import canvas as plot_canvas

    original = plot_canvas.Canvas
    plot_canvas.Canvas = Recorder
    try:
        plot.render(scene.skeleton, positions, plot.PlotSpec(320, 240, [("side", 90.0, 0.0)], labels=True))
    finally:
        plot_canvas.Canvas = original
    strings = [t[2] for t in texts]
    assert "l_hip, r_hip" in strings and not any(s.endswith("+1") or s.endswith("+2") for s in strings)
    assert any(s.startswith("[1] ") for s in strings)
    for x, y, string, size, _ in texts:
        assert 2 <= x and x + raster.text_width(string, size) <= 318 and y <= 238, string


@pytest.mark.parametrize("grid", [[], ["--grid"]])
def test_each_gif_frame_says_which_frame_it_is(tmp_path, grid):
    import OpenImageIO as oiio

    out = tmp_path / "h.gif"
    r = run_fk("plot", SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb", "--fps", "2", *grid,
               "--size", "320x240", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    frames = [oiio.ImageBuf(str(out), k, 0).get_pixels(oiio.FLOAT)[..., :3] for k in range(5)]
    corners = [f[4:26, 200:].min(axis=2) for f in frames]        # the counter, right of the title
    for k, corner in enumerate(corners):
        assert (corner < 0.5).sum() > 20, k
        if k:
            assert np.abs(corner - corners[k - 1]).max() > 0.5      # a different time in each frame
    if grid:              # the current frame's panel is boxed: the sheets differ beyond the counter too
        assert np.abs(frames[0][30:] - frames[1][30:]).max() > 0.5


def test_a_contact_sheet_of_arm4_shows_its_rest_frame_side_on(tmp_path):
    out = tmp_path / "g.png"
    r = run_fk("plot", SAMPLES / "arm4" / "arm4.json", "-a", SAMPLES / "arm4" / "arm4.angles.csv", "--grid",
               "--size", "480x360", "-o", out, "-q")
    assert r.returncode == 0, r.stderr.decode()
    _, px = read(out)
    sheet = layout.Sheet(6, 480, 360)
    first = px[int(sheet.y0[0] + sheet.caption_band):int(sheet.y0[0] + sheet.ph), :int(sheet.pw), :3]
    xs = np.nonzero((first.min(axis=2) < 0.8).any(axis=0))[0]
    assert xs.max() - xs.min() > 0.4 * sheet.pw             # the straight arm of frame 0, not a dot


@pytest.mark.parametrize("args", [["--grid", "--size", "120x90"], ["--size", "100x30"]])
def test_an_image_too_small_for_its_captions_says_so(tmp_path, args):
    out = tmp_path / "s.png"
    r = run_fk("plot", SAMPLES / "arm4" / "arm4.json", "-a", SAMPLES / "arm4" / "arm4.angles.csv", *args, "-o", out)
    err = r.stderr.decode()
    assert r.returncode == 2 and "--size: the image is too small" in err and "overflows" not in err
    assert err.count("\n") == 1 and not out.exists()
