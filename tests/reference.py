"""An independent forward-kinematics reference, for tests only.

Written from the tutorial's formulas with nothing shared with fkcore: the
rotation matrices with np.cos/np.sin, each joint's local matrix composed
explicitly, and every joint's world matrix as the plain product from the
joint up to its root, per frame:  p_i = 0 T_i R(theta_{i-1}) ... T_root.
"""

from __future__ import annotations

import numpy as np


def rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, s, 0], [0, -s, c, 0], [0, 0, 0, 1.0]])


def ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, -s, 0], [0, 1, 0, 0], [s, 0, c, 0], [0, 0, 0, 1.0]])


def rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, s, 0, 0], [-s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def t(x, y, z):
    m = np.eye(4)
    m[3, :3] = (x, y, z)
    return m


def axis_rotation(axis, angle):
    """Row-vector rotation about a unit axis (transpose of Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    c, s = np.cos(angle), np.sin(angle)
    kx, ky, kz = k
    col = np.array([
        [c + kx * kx * (1 - c), kx * ky * (1 - c) - kz * s, kx * kz * (1 - c) + ky * s],
        [ky * kx * (1 - c) + kz * s, c + ky * ky * (1 - c), ky * kz * (1 - c) - kx * s],
        [kz * kx * (1 - c) - ky * s, kz * ky * (1 - c) + kx * s, c + kz * kz * (1 - c)],
    ])
    m = np.eye(4)
    m[:3, :3] = col.T
    return m


AXES = {"x": rx, "y": ry, "z": rz}


def motion(joint: dict, values_rad_or_len: list[float]) -> np.ndarray:
    """The joint's motion R @ T from a hierarchy-JSON joint dict."""
    v = list(values_rad_or_len)
    m = np.eye(4)
    rot = joint.get("rotate")
    if rot == "ypr":
        yaw, pitch, roll = v[:3]
        m = rz(roll) @ rx(pitch) @ ry(yaw)
        v = v[3:]
    elif isinstance(rot, str):
        for letter in rot:
            m = m @ AXES[letter](v.pop(0))
    elif rot is not None:
        m = axis_rotation(rot, v.pop(0))
    move = joint.get("translate")
    if isinstance(move, str):
        d = [0.0, 0.0, 0.0]
        for letter in move:
            d["xyz".index(letter)] = v.pop(0)
        m = m @ t(*d)
    elif move is not None:
        k = np.asarray(move, dtype=float) / np.linalg.norm(move)
        m = m @ t(*(k * v.pop(0)))
    assert not v
    return m


def rest(joint: dict, angle_scale=np.pi / 180) -> np.ndarray:
    m = t(*joint.get("offset", (0, 0, 0)))
    rr = joint.get("rest_rotation")
    if rr is not None and len(rr) == 3:
        yaw, pitch, roll = np.asarray(rr) * angle_scale
        m = rz(roll) @ rx(pitch) @ ry(yaw) @ m
    elif rr is not None:
        w, x, y, z = np.asarray(rr, dtype=float) / np.linalg.norm(rr)
        col = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])
        r = np.eye(4)
        r[:3, :3] = col.T
        m = r @ m
    return m


def value_count(joint: dict) -> int:
    rot, move = joint.get("rotate"), joint.get("translate")
    n = 0
    if rot == "ypr":
        n += 3
    elif isinstance(rot, str):
        n += len(rot)
    elif rot is not None:
        n += 1
    if isinstance(move, str):
        n += len(move)
    elif move is not None:
        n += 1
    return n


def world_positions(doc: dict, frames: list[dict], angle_scale=np.pi / 180):
    """{joint name: (F, 4, 4)} by the root-to-joint product, frame by frame.

    ``frames`` holds {joint: [values]} with angles in degrees (times
    ``angle_scale``) and distances as lengths.
    """
    joints = {j["name"]: j for j in doc["joints"]}
    out = {name: [] for name in joints}
    rests = {name: rest(joint, angle_scale) for name, joint in joints.items()}     # the same every frame
    for frame in frames:
        local = {}
        for name, joint in joints.items():
            n = value_count(joint)
            raw = frame.get(name, [0.0] * n)
            raw = raw if isinstance(raw, list) else [raw]
            n_rot = n - (0 if joint.get("translate") is None else (1 if not isinstance(joint["translate"], str) else len(joint["translate"])))
            vals = [x * angle_scale if i < n_rot else x for i, x in enumerate(raw)]
            local[name] = motion(joint, vals) @ rests[name]
        for name in joints:
            m = np.eye(4)
            j = name
            while j is not None:
                m = m @ local[j]
                j = joints[j].get("parent")
            out[name].append(m)
    return {name: np.array(ms) for name, ms in out.items()}
