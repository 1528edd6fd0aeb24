"""URDF robots (``.urdf``): links and joints into a Skeleton.

Every URDF link is one fk joint, named by the link: its parent is the parent
link, its rest transform the URDF joint's ``<origin>`` (``xyz``, then
fixed-axis ``rpy``: ``R = Rz(yaw) Ry(pitch) Rx(roll)`` in column form) and
its channel the URDF joint's motion, in the joint's frame:

* revolute, continuous: one angle about ``<axis>`` (default 1 0 0);
* prismatic: one distance along ``<axis>``;
* fixed: none;
* floating: rotate "xyz" (roll, pitch, yaw about the joint frame's fixed
  axes, URDF's rpy) and translate "xyz" (three values each);
* planar: two distances in the plane across ``<axis>``, which must lie
  along x, y or z (axis z: translate "xy").

Angle sets and ``--set`` name URDF joints: each joint name is an alias of
its child link. ``<limit lower upper>`` (radians or metres in the file)
become the skeleton's limits for revolute and prismatic joints. A
``<mimic joint multiplier offset>`` joint follows its leader (``Skeleton.mimics``):
its value is ``leader * multiplier + offset`` (radians, metres). What it
holds with its leaders at 0 is folded into its rest transform, so that its
motion is ``leader * multiplier``; giving it a value of its own is an error.

The XML is parsed with defusedxml (no entity expansion, no external
entities or DTDs fetched), imported only here; every message names the
file, the line and the element.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ... import transforms
from ...errors import InputError
from ...files import read_input
from ...limits import check
from ...poses import parse_number
from ...scene import Scene
from ...skeleton import Channels, JointSpec, Skeleton, did_you_mean
from .state import UrdfJoint, UrdfState, Visual

MAX_BYTES = 64 << 20
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_PLANES = {"x": "yz", "y": "xz", "z": "xy"}


class Node:
    """One XML element: its tag, attributes, line and children."""

    __slots__ = ("tag", "attrib", "line", "children")

    def __init__(self, tag, attrib, line):
        self.tag, self.attrib, self.line, self.children = tag, attrib, line, []

    def find(self, tag):
        return next((c for c in self.children if c.tag == tag), None)

    def findall(self, tag):
        return [c for c in self.children if c.tag == tag]


def parse_xml(data: bytes, source: str) -> Node:
    """The document's root element, parsed without expanding entities;
    InputError naming the line for malformed or hostile XML."""
    import xml.sax

    from defusedxml import DefusedXmlException
    from defusedxml.expatreader import create_parser

    class Builder(xml.sax.handler.ContentHandler):
        def __init__(self):
            super().__init__()
            self.stack, self.root, self.count, self.locator = [], None, 0, None

        def setDocumentLocator(self, locator):
            self.locator = locator

        def startElement(self, name, attrs):
            self.count += 1
            if self.count % 4096 == 0:
                check("elements", self.count, "the URDF's XML elements", source)
            node = Node(name, dict(attrs.items()), self.locator.getLineNumber() if self.locator else 0)
            if self.stack:
                self.stack[-1].children.append(node)
            else:
                self.root = node
            self.stack.append(node)

        def endElement(self, name):
            self.stack.pop()

    parser = create_parser()
    builder = Builder()
    parser.setContentHandler(builder)
    parser.setFeature(xml.sax.handler.feature_external_ges, False)
    import io

    try:
        parser.parse(io.BytesIO(data))
    except xml.sax.SAXParseException as err:
        raise InputError(f"line {err.getLineNumber()}: not well-formed XML ({err.getMessage()})", source) from None
    except DefusedXmlException as err:
        line = builder.locator.getLineNumber() if builder.locator else "?"
        raise InputError(f"line {line}: {_defused_message(err)}; fk does not expand XML entities", source) from None
    check("elements", builder.count, "the URDF's XML elements", source)
    if builder.root is None:
        raise InputError("has no XML element", source)
    return builder.root


def _defused_message(err) -> str:
    name = type(err).__name__
    if name == "EntitiesForbidden":
        return f"the XML declares the entity {err.name!r}"
    if name == "ExternalReferenceForbidden":
        return "the XML refers to an external entity"
    if name == "DTDForbidden":
        return "the XML has a DTD"
    return f"refused XML ({name})"


def read(path, *, allow_external_assets: bool = False, package_path=(), **_options) -> Scene:
    source = str(path)
    data = read_input(path, max_bytes=MAX_BYTES, what="a URDF robot")
    root = parse_xml(data, source)
    return build(root, source, package_paths=_package_paths(package_path),
                 allow_external_assets=allow_external_assets)


def _package_paths(items) -> dict:
    """``--package-path NAME=DIR`` items as {name: resolved folder}."""
    found = {}
    for item in items or ():
        name, sep, folder = str(item).partition("=")
        name = name.strip()
        if not sep or not name or not folder or "/" in name:
            raise InputError(f"expected NAME=DIR (a package name and its folder), got {item!r}", "--package-path")
        path = Path(folder).expanduser()
        if not path.is_dir():
            raise InputError(f"package {name!r}: {folder!r} is not a folder", "--package-path")
        found[name] = path.resolve()
    return found


class _Where:
    """Messages naming the file, the line and the element."""

    def __init__(self, source):
        self.source = source

    def fail(self, node: Node, message: str):
        text = f"line {node.line}: <{shorten(node.tag, 60)}>: {message}"
        raise InputError(shorten(text, 600), self.source)


def shorten(text: str, width: int) -> str:
    """``text`` cut to ``width`` characters (a hostile name may be huge)."""
    return text if len(text) <= width else text[: width - 3] + "..."


def build(root: Node, source: str, package_paths=None, allow_external_assets: bool = False) -> Scene:
    where = _Where(source)
    if root.tag != "robot":
        where.fail(root, "the root element must be <robot>")
    robot = root.attrib.get("name", "")
    macro = next((node for node in root.children if node.tag.startswith("xacro:")), None)
    if macro is not None:
        where.fail(macro, "this is a xacro file: expand it to URDF first (xacro FILE.xacro > FILE.urdf)")
    links: dict[str, Node] = {}
    for node in root.findall("link"):
        name = _name(node, where)
        if name in links:
            where.fail(node, f"link {name!r} is defined twice (first on line {links[name].line})")
        links[name] = node
    if not links:
        where.fail(root, "the robot has no <link>")
    check("elements", len(links), "the URDF's links", source)
    materials = _materials(root, where)
    joints: list[tuple[Node, UrdfJoint]] = []
    parent_of: dict[str, tuple[str, Node]] = {}
    joint_names: dict[str, Node] = {}
    for node in root.findall("joint"):
        name = _name(node, where)
        if name in joint_names:
            where.fail(node, f"joint {name!r} is defined twice (first on line {joint_names[name].line})")
        joint_names[name] = node
        kind = node.attrib.get("type")
        if kind not in JOINT_TYPES:
            where.fail(node, f"joint {name!r}: type must be one of {', '.join(JOINT_TYPES)}; got {kind!r}")
        ends = []
        for end in ("parent", "child"):
            element = node.find(end)
            if element is None or not element.attrib.get("link"):
                where.fail(node, f"joint {name!r}: needs <{end} link=\"...\"/>")
            link = element.attrib["link"]
            if link not in links:
                where.fail(element, f"joint {name!r}: unknown {end} link {link!r}{did_you_mean(link, links)}")
            ends.append(link)
        parent, child = ends
        if parent == child:
            where.fail(node, f"joint {name!r}: link {child!r} is its own parent")
        if child in parent_of:
            first = parent_of[child][1]
            where.fail(node, f"joint {name!r}: link {child!r} already has a parent (joint "
                             f"{first.attrib['name']!r}, line {first.line}); a URDF robot is a tree")
        parent_of[child] = (parent, node)
        joints.append((node, UrdfJoint(name=name, type=kind, parent=parent, child=child, line=node.line)))
    roots = [name for name in links if name not in parent_of]
    if len(roots) > 1:
        shown = ", ".join(map(repr, roots[:5])) + (f" and {len(roots) - 5:,} more" if len(roots) > 5 else "")
        where.fail(root, f"the robot has {len(roots):,} root links ({shown}); a URDF robot is one tree")
    for name, node in joint_names.items():
        if name in links and parent_of.get(name, (None, None))[1] is not node:
            where.fail(node, f"joint {name!r} has the name of another link; angle sets name URDF joints, and "
                             f"{name!r} would name both")
    mimics, order = _read_mimics(joints, where)
    specs = []
    by_child = {info.child: (node, info) for node, info in joints}
    for link in links:
        if link not in by_child:
            specs.append(JointSpec(name=link, parent=None, rest_local=np.eye(4),
                                   attributes={"urdf_joint": None, "urdf_type": None}))
            continue
        node, info = by_child[link]
        if info.name in mimics:
            leader, multiplier, rest_value, offset = mimics[info.name]
            info.mimic = {"joint": leader, "multiplier": multiplier, "offset": offset}
        specs.append(_joint_spec(node, info, where, mimics[info.name][2] if info.name in mimics else 0.0))
    skeleton = Skeleton.from_joints(specs, source)
    skeleton.aliases = {info.name: skeleton.index[info.child] for _, info in joints if info.name != info.child}
    skeleton.mimics = _mimics(mimics, order, joints, skeleton)
    visuals = []
    for link, node in links.items():
        for visual in node.findall("visual"):
            visuals.append(_visual(link, visual, materials, where))
    check("elements", len(visuals), "the URDF's visual elements", source)
    state = UrdfState(robot=robot, joints=[info for _, info in joints], visuals=visuals,
                      package_paths=dict(package_paths or {}), allow_external_assets=allow_external_assets)
    return Scene(skeleton=skeleton, source=source, format="urdf", name=robot or None, length_unit="m",
                 up_axis="z", state=state)


ONE_VALUE = ("revolute", "continuous", "prismatic")


def _read_mimics(joints, where: _Where) -> tuple[dict, list]:
    """The robot's ``<mimic joint multiplier offset>`` elements: ({joint:
    (leader, multiplier, rest value, offset)}, joints leaders first). A mimic's rest
    value is what it holds when every other joint is at 0 (its offset, plus
    its multiplier times its leader's rest value), in radians or metres."""
    by_name = {info.name: (node, info) for node, info in joints}
    follows = {}
    for node, info in joints:
        mimic = node.find("mimic")
        if mimic is None:
            continue

        def fail(message, mimic=mimic, info=info):
            where.fail(mimic, f"joint {info.name!r}: {message}")

        leader = mimic.attrib.get("joint")
        if not leader:
            fail("<mimic> needs joint")
        if leader not in by_name:
            fail(f"mimics unknown joint {leader!r}{did_you_mean(leader, by_name)}")
        if leader == info.name:
            fail("mimics itself")
        for name in (info.name, leader):
            if by_name[name][1].type not in ONE_VALUE:
                fail(f"joint {name!r} is {by_name[name][1].type}: a mimic joint and the joint it mimics have "
                     "one value each (revolute, continuous or prismatic)")
        multiplier = _number(mimic, "multiplier", lambda e, m: fail(m), default=1.0)
        offset = _number(mimic, "offset", lambda e, m: fail(m), default=0.0)
        follows[info.name] = (leader, multiplier, offset, mimic)
    rest, order = {}, []
    for name in follows:
        chain = []
        while name in follows and name not in rest:
            if name in chain:
                where.fail(follows[name][3], "mimic joints form a cycle: "
                           + " -> ".join(chain[chain.index(name):] + [name]))
            chain.append(name)
            name = follows[name][0]
        for name in reversed(chain):
            leader, multiplier, offset, mimic = follows[name]
            value = offset + multiplier * rest.get(leader, 0.0)
            if not math.isfinite(value):
                where.fail(mimic, f"joint {name!r}: its offsets and multipliers overflow")
            rest[name] = value
            order.append(name)
    return {name: (follows[name][0], follows[name][1], rest[name], follows[name][2]) for name in order}, order


def _mimics(mimics: dict, order: list, joints, skeleton: Skeleton) -> tuple:
    """``Skeleton.mimics``: (value, leader's value, multiplier, 0), leaders
    first; the rest values are in the mimics' rest transforms."""
    child = {info.name: info.child for _, info in joints}
    start = lambda name: int(skeleton.value_start[skeleton.index[child[name]]])      # noqa: E731
    return tuple((start(name), start(mimics[name][0]), mimics[name][1], 0.0) for name in order)


def _name(node: Node, where: _Where) -> str:
    name = node.attrib.get("name")
    if not name:
        where.fail(node, "needs a name")
    return name


def _joint_spec(node: Node, info: UrdfJoint, where: _Where, rest_value: float = 0.0) -> JointSpec:
    name, kind = info.name, info.type

    def fail(element, message):
        where.fail(element, f"joint {name!r}: {message}")

    rest = _origin(node.find("origin"), lambda e, m: fail(e, m))
    axis_node = node.find("axis")
    axis = (1.0, 0.0, 0.0)
    if axis_node is not None and kind != "fixed":
        raw = _numbers(axis_node, "xyz", 3, lambda e, m: fail(e, m), default=None)
        if raw is None:
            fail(axis_node, "<axis> needs xyz")
        if not any(raw):
            fail(axis_node, "axis 0 0 0 has no direction")
        axis = tuple(float(v) for v in transforms.unit_vectors(np.array(raw)))
    limits = None
    if kind in ("revolute", "continuous"):
        channels = Channels(rotate=axis)
    elif kind == "prismatic":
        channels = Channels(translate=axis)
    elif kind == "floating":
        channels = Channels(rotate="xyz", translate="xyz")
    elif kind == "planar":
        letter = next((c for c, v in zip("xyz", axis) if abs(v) == 1.0), None)
        if letter is None:
            fail(axis_node if axis_node is not None else node,
                 "fk reads planar joints whose axis lies along x, y or z")
        channels = Channels(translate=_PLANES[letter])
    else:
        channels = Channels()
    if kind in ("revolute", "prismatic"):
        limit = node.find("limit")
        if limit is None:
            fail(node, f"a {kind} joint needs <limit lower=\"...\" upper=\"...\"/>")
        lower = _number(limit, "lower", lambda e, m: fail(e, m), default=0.0)
        upper = _number(limit, "upper", lambda e, m: fail(e, m), default=0.0)
        if lower > upper:
            fail(limit, f"limit lower {lower:g} is above upper {upper:g}")
        limits = ((lower, upper),)
    if rest_value:
        # a mimic's rest value goes into its rest transform (about or along one
        # axis, Motion(a + b) = Motion(a) Motion(b)): every writer then has the
        # robot's true rest pose, and the mimic's value is its leader's times
        # the multiplier
        motion = transforms.rotation_axis(channels.rotate, rest_value) if channels.rotate is not None else \
            transforms.translation(rest_value * np.asarray(channels.translate))
        rest = motion @ rest
        if limits is not None:
            limits = ((limits[0][0] - rest_value, limits[0][1] - rest_value),)
    return JointSpec(name=info.child, parent=info.parent, rest_local=rest, channels=channels, limits=limits,
                     attributes={"urdf_joint": name, "urdf_type": kind})


def _origin(node: Node | None, fail) -> np.ndarray:
    """An ``<origin xyz rpy>`` as a row-vector transform: rotate by the
    fixed-axis roll, pitch, yaw, then move by xyz."""
    if node is None:
        return np.eye(4)
    xyz = _numbers(node, "xyz", 3, fail)
    roll, pitch, yaw = _numbers(node, "rpy", 3, fail)
    return transforms.rotation_euler("xyz", (roll, pitch, yaw)) @ transforms.translation(xyz)


_XML_SPACE = str.maketrans("\t\n\r", "   ")


def _numbers(node: Node, key: str, count: int, fail, default=(0.0, 0.0, 0.0)):
    text = node.attrib.get(key)
    if text is None:
        return default
    # Plain decimals between XML's spaces, as urdfdom reads them: float()
    # alone takes "1_0" (10), other scripts' digits, and str.split() cuts at
    # a no-break space.
    parts = text.translate(_XML_SPACE).split(" ")
    try:
        values = tuple(parse_number(p) for p in parts if p)
    except ValueError:
        values = None
    if values is None or len(values) != count or not all(math.isfinite(v) for v in values):
        shown = text if len(text) <= 60 else text[:57] + "..."
        fail(node, f"{key} must be {count} finite numbers; got {shown!r}")
    return values


def _number(node: Node, key: str, fail, default=None):
    if key not in node.attrib:
        if default is None:
            fail(node, f"needs {key}")
        return default
    return _numbers(node, key, 1, fail)[0]


def _color(node: Node, fail):
    color = node.find("color")
    if color is None:
        return None
    rgba = _numbers(color, "rgba", 4, fail, default=None)
    if rgba is None:
        fail(color, "<color> needs rgba")
    if not all(0.0 <= v <= 1.0 for v in rgba):
        fail(color, f"rgba must be 4 numbers from 0 to 1; got {color.attrib['rgba']!r}")
    return rgba


def _materials(root: Node, where: _Where) -> dict:
    """The robot's named materials: name -> RGBA or None (a texture only)."""
    found = {}
    for node in root.findall("material"):
        found[_name(node, where)] = _color(node, where.fail)
    return found


def _visual(link: str, node: Node, materials: dict, where: _Where) -> Visual:
    def fail(element, message):
        where.fail(element, f"link {link!r}: {message}")

    origin = _origin(node.find("origin"), fail)
    geometry = node.find("geometry")
    if geometry is None or not geometry.children:
        fail(node, "<visual> needs <geometry> with a box, cylinder, sphere or mesh")
    shape = geometry.children[0]
    size, filename, scale = (), None, (1.0, 1.0, 1.0)
    if shape.tag == "box":
        size = _numbers(shape, "size", 3, fail, default=None)
        if size is None:
            fail(shape, "<box> needs size")
    elif shape.tag == "cylinder":
        size = (_number(shape, "radius", fail), _number(shape, "length", fail))
    elif shape.tag == "sphere":
        size = (_number(shape, "radius", fail),)
    elif shape.tag == "mesh":
        filename = shape.attrib.get("filename")
        if not filename:
            fail(shape, "<mesh> needs filename")
        scale = _numbers(shape, "scale", 3, fail, default=(1.0, 1.0, 1.0))
    else:
        fail(shape, "geometry must be a box, cylinder, sphere or mesh")
    if any(v <= 0.0 for v in size):
        fail(shape, f"sizes must be above 0; got {' '.join(f'{v:g}' for v in size)}")
    color = None
    material = node.find("material")
    if material is not None:
        color = _color(material, fail)
        if color is None and material.attrib.get("name") in materials:
            color = materials[material.attrib["name"]]
    return Visual(link=link, line=node.line, origin=origin, shape=shape.tag, size=tuple(size), filename=filename,
                  scale=tuple(scale), color=None if color is None else tuple(color))


def describe(scene) -> dict:
    state = scene.state
    kinds = {}
    for joint in state.joints:
        kinds[joint.type] = kinds.get(joint.type, 0) + 1
    return {"robot": state.robot,
            "urdf_joints": [{"name": j.name, "type": j.type, "parent": j.parent, "child": j.child,
                             **({"mimic": j.mimic} if j.mimic else {})} for j in state.joints],
            "joint_types": kinds,
            "visuals": len(state.visuals)}
