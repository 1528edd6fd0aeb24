"""Joint labels (``--labels``): which joints share one, and where each goes.

Mirrored limbs in a front view put their joints side by side, and a side
view puts them on each other: labels at a fixed offset would run together.
"""

from __future__ import annotations

import numpy as np

from ..raster import text_width

LABEL_SIZE = 11                 # pixels: joint labels


NAMED_IN_LABEL = 4              # joints a shared label names; more are listed in a footnote


def coincident_groups(points: np.ndarray, names: list[str], width: float, notes: list | None = None):
    """Joints that fall on one spot in this view (a side view puts left and
    right limbs on each other) share one label: [first joint of each group],
    ["l_hip, r_hip", "l_clavicle, r_clavicle, chest", "neck +4 [1]", ...].

    A label names up to ``NAMED_IN_LABEL`` joints; a larger group's label
    names its first and a footnote number, and ``notes`` (when given) gets
    "[1] neck, head, ..." naming them all (without ``notes``: all in the label).

    points : (J, 2) pixels; joints closer than 1.5 stroke widths share."""
    firsts, groups = [], []
    leaders = np.empty((len(points), 2))        # the points of ``firsts``, in order
    for j, point in enumerate(points):
        # (one array operation over the groups so far: a thousand joints
        # are a thousand of them, not half a million distances in Python)
        near = np.flatnonzero(np.hypot(*(point - leaders[:len(firsts)]).T) < width * 1.5)
        if len(near):
            groups[int(near[0])].append(names[j])
        else:
            leaders[len(firsts)] = point
            firsts.append(j)
            groups.append([names[j]])
    captions = []
    for g in groups:
        if len(g) <= NAMED_IN_LABEL or notes is None:
            captions.append(", ".join(g))
        else:
            notes.append(f"[{len(notes) + 1}] {', '.join(g)}")
            captions.append(f"{g[0]} +{len(g) - 1} [{len(notes)}]")
    return firsts, captions


def labelling_work(n_joints: int, n_bones: int) -> int:
    """Array elements that grouping and placing one frame's labels may
    compute (``coincident_groups``, ``label_spots``): each joint is measured
    against the groups before it, and each of its 8 spots against the other
    joints, every bone (some four arrays of the spots by the bones: the
    length of it inside the spot) and the labels placed before it."""
    return n_joints * n_joints + n_joints * 8 * (2 * n_joints + 4 * n_bones)


def label_spots(points: np.ndarray, names: list[str], width: float, size, bones) -> list[tuple[float, float]]:
    """Where each joint's label starts (its baseline's left end): at the first
    of eight spots around the joint (right, left, the diagonals, above, below) that
    overlaps no label placed before it, no joint, no bone and the image's
    edge, else at the spot that overlaps them least.

    points : (J, 2) pixels of the labelled joints; names: their captions;
    width: the stroke width; size: the image's (width, height); bones:
    (a (B, 2), b (B, 2)) pixels of the bones' ends (sampled along them)."""
    ascent, descent = LABEL_SIZE * 0.75, LABEL_SIZE * 0.25
    gap = width * 1.6 + 2
    r = width * 1.2
    joints = np.column_stack([points - r, points + r])                     # (J, 4) boxes: x0, y0, x1, y1
    a, b = bones
    frame = np.array([0.0, 0.0, float(size[0]), float(size[1])])
    placed: list[np.ndarray] = []
    spots = []
    for j, ((x, y), name) in enumerate(zip(points, names)):
        w = text_width(name, LABEL_SIZE)
        mid = y + (ascent - descent) / 2                    # a baseline that centres the text on the joint
        diag = gap * 0.75
        candidates = [(x + gap, mid), (x - gap - w, mid), (x + diag, y - diag), (x + diag, y + diag + ascent),
                      (x - diag - w, y - diag), (x - diag - w, y + diag + ascent),
                      (x - w / 2, y - gap), (x - w / 2, y + gap + ascent)]
        boxes = np.array([[bx, by - ascent, bx + w, by + descent] for bx, by in candidates])
        # text over a bone still reads; text over text does not
        cost = overlap_areas(boxes, np.delete(joints, j, axis=0)).sum(axis=1)
        cost += width * lengths_inside(boxes, a, b, pad=width / 2).sum(axis=1)
        if placed:
            cost += 8 * overlap_areas(boxes, np.array(placed)).sum(axis=1)
        inside = np.clip(np.minimum(boxes[:, 2:], frame[2:]) - np.maximum(boxes[:, :2], frame[:2]), 0, None).prod(axis=1)
        cost += (w * (ascent + descent) - inside) * 16                  # what falls off the image counts most
        # the first of the cheapest (a tolerance: the edge term's rounding, 1e-13, had ordered equal spots)
        best = int(np.flatnonzero(cost <= cost.min() + 1e-6)[0])
        placed.append(boxes[best])
        spots.append(candidates[best])
    return spots


def lengths_inside(boxes: np.ndarray, a: np.ndarray, b: np.ndarray, pad: float = 0.0) -> np.ndarray:
    """Lengths (len(boxes), len(a)) of the segments a-b inside each box
    (x0, y0, x1, y1) grown by ``pad``: the whole bone, wherever it crosses
    a label's box, not points sampled along it (a long bone ran between
    the samples and through a label)."""
    if not len(a):
        return np.zeros((len(boxes), 0))
    t0 = np.zeros((len(boxes), len(a)))
    t1 = np.ones((len(boxes), len(a)))
    d = b - a
    for axis in (0, 1):
        lo = boxes[:, None, axis] - pad - a[None, :, axis]            # the slab, relative to a
        hi = boxes[:, None, axis + 2] + pad - a[None, :, axis]
        step = d[None, :, axis]
        flat = step == 0
        safe = np.where(flat, 1.0, step)
        enter, leave = np.minimum(lo / safe, hi / safe), np.maximum(lo / safe, hi / safe)
        # a segment along the slab is inside it everywhere or nowhere
        inside = (lo <= 0) & (hi >= 0)
        enter = np.where(flat, np.where(inside, -np.inf, np.inf), enter)
        leave = np.where(flat, np.where(inside, np.inf, -np.inf), leave)
        t0, t1 = np.maximum(t0, enter), np.minimum(t1, leave)
    return np.clip(t1 - t0, 0, None) * np.linalg.norm(d, axis=1)[None, :]


def overlap_areas(boxes: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Areas (len(boxes), len(others)) shared by boxes (x0, y0, x1, y1)."""
    if not len(others):
        return np.zeros((len(boxes), 0))
    w = np.minimum(boxes[:, None, 2], others[None, :, 2]) - np.maximum(boxes[:, None, 0], others[None, :, 0])
    h = np.minimum(boxes[:, None, 3], others[None, :, 3]) - np.maximum(boxes[:, None, 1], others[None, :, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)
