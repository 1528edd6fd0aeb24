"""Shapes fk builds: the tutorial's tapered cylinder (frustum), cone, sphere,
capsule and box, in a fixed vertex order (outputs compare vertex by vertex),
and bones drawn as stand-ins when a hierarchy has no geometry of its own."""

from __future__ import annotations

import math

import numpy as np

from . import transforms
from .errors import InputError
from .meshes import Mesh

# Mesh files store vertices as 32-bit floats (glTF, STL, USD points): built
# geometry must fit in them.
FLOAT32_MAX = float(np.finfo(np.float32).max)

DEFAULT_SEGMENTS = 16


def bone_stand_ins(sk, source: str) -> list[Mesh]:
    """Every bone (joint to child) as the tutorial's tapered cylinder, radii
    0.1 and 0.01 of its length, rigid on its joint: what a hierarchy with no
    geometry of its own (JSON without any, BVH) is drawn as."""
    parts = []
    for j in range(sk.n_joints):
        for child in sk.children[j]:
            offset = sk.rest_local[child, 3, :3]
            # an offset of 1e300 overflows here: its vertices come out inf or
            # NaN, which the mesh's own check refuses naming it (numpy's
            # warnings would be lines of their own before that one)
            with np.errstate(over="ignore", invalid="ignore"):
                length = float(np.linalg.norm(offset))
                if length == 0.0:
                    continue
                positions, faces = frustum(0.1 * length, 0.01 * length, length, DEFAULT_SEGMENTS)
                positions = positions @ align_z(offset)[:3, :3]
            parts.append(Mesh(name=f"{sk.names[j]}->{sk.names[child]}", positions=positions, faces=faces, joint=j))
    if not parts:
        raise InputError("has no bones of any length to draw, and no geometry", source)
    return parts


def require_storable(positions: np.ndarray, where: str, source: str) -> None:
    """Generated vertices must be finite and fit in a 32-bit float (a radius
    of 1e308, a zero quaternion or a huge scale must not reach a file as inf)."""
    if not np.all(np.isfinite(positions)):
        raise InputError(f"{where}: its vertices are not finite (its sizes, scale or rotation overflow "
                         "or are degenerate)", source)
    largest = float(np.abs(positions).max()) if positions.size else 0.0
    if largest > FLOAT32_MAX:
        raise InputError(f"{where}: its vertices reach {largest:g}, beyond what mesh files store "
                         f"(32-bit floats, up to {FLOAT32_MAX:.3g})", source)


def align_z(direction) -> np.ndarray:
    """Row-vector rotation (4x4) taking +Z onto ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s, c = np.linalg.norm(axis), float(z @ d)
    if s < 1e-12:
        return np.eye(4) if c > 0 else transforms.rotation_x(math.pi)
    return transforms.rotation_axis(axis, math.atan2(s, c))


def frustum(r0: float, r1: float, length: float, segments: int):
    """A tapered cylinder along +Z from z = 0 (radius r0) to z = length
    (radius r1), capped, faces wound outward; a zero radius ends in an apex."""
    if r0 <= 0.0 and r1 <= 0.0:
        raise ValueError("a frustum needs a radius above zero at one end at least")
    a = np.arange(segments) * (2 * math.pi / segments)
    ring = np.stack([np.cos(a), np.sin(a), np.zeros(segments)], axis=1)
    k = np.arange(segments)
    n = (k + 1) % segments
    if r0 > 0.0 and r1 > 0.0:
        verts = np.concatenate([ring * r0, ring * r1 + [0, 0, length], [[0, 0, 0], [0, 0, length]]])
        b, t, cb, ct = k, k + segments, 2 * segments, 2 * segments + 1
        faces = np.concatenate([np.stack([b, n, n + segments], 1), np.stack([b, n + segments, t], 1),
                                np.stack([np.full(segments, cb), n, b], 1),
                                np.stack([np.full(segments, ct), t, n + segments], 1)])
    elif r1 <= 0.0:                       # a cone: apex at the far end
        verts = np.concatenate([ring * r0, [[0, 0, length], [0, 0, 0]]])
        apex, cb = segments, segments + 1
        faces = np.concatenate([np.stack([k, n, np.full(segments, apex)], 1),
                                np.stack([np.full(segments, cb), n, k], 1)])
    else:                                 # apex at the joint
        verts = np.concatenate([[[0, 0, 0]], ring * r1 + [0, 0, length], [[0, 0, length]]])
        apex, ct = 0, segments + 1
        faces = np.concatenate([np.stack([np.full(segments, apex), n + 1, k + 1], 1),
                                np.stack([np.full(segments, ct), k + 1, n + 1], 1)])
    return np.asarray(verts, dtype=np.float64), faces.astype(np.int64)


def sphere(radius: float, segments: int):
    """A UV sphere centred at the origin."""
    rings = max(2, segments // 2)
    verts = [[0.0, 0.0, -radius]]
    for i in range(1, rings):
        phi = -math.pi / 2 + math.pi * i / rings
        for k in range(segments):
            a = 2 * math.pi * k / segments
            verts.append([radius * math.cos(phi) * math.cos(a), radius * math.cos(phi) * math.sin(a),
                          radius * math.sin(phi)])
    verts.append([0.0, 0.0, radius])
    top = len(verts) - 1
    faces = []
    for k in range(segments):
        faces.append([0, 1 + (k + 1) % segments, 1 + k])
    for i in range(rings - 2):
        base = 1 + i * segments
        for k in range(segments):
            a, b = base + k, base + (k + 1) % segments
            faces += [[a, b, b + segments], [a, b + segments, a + segments]]
    last = 1 + (rings - 2) * segments
    for k in range(segments):
        faces.append([last + k, last + (k + 1) % segments, top])
    return np.array(verts), np.array(faces, dtype=np.int64)


def capsule(radius: float, length: float, segments: int):
    """A capsule along +Z spanning z = 0 .. length (hemispheres included)."""
    positions, faces = sphere(radius, segments if segments % 2 == 0 else segments + 1)
    upper = positions[:, 2] > 1e-12 * radius
    positions = positions.copy()
    positions[:, 2] += radius
    positions[upper, 2] += length - 2 * radius
    return positions, faces


def box(width: float, depth: float, length: float):
    """A box of width x depth across, along +Z from 0 to length."""
    x, y = width / 2, depth / 2
    verts = np.array([[-x, -y, 0], [x, -y, 0], [x, y, 0], [-x, y, 0],
                      [-x, -y, length], [x, -y, length], [x, y, length], [-x, y, length]], dtype=np.float64)
    faces = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                      [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int64)
    return verts, faces
