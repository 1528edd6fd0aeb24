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
    joints, 4 points along every bone and the labels placed before it."""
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
    along = np.concatenate([a + (b - a) * t for t in (0.2, 0.4, 0.6, 0.8)])
    strokes = np.column_stack([along - width / 2, along + width / 2])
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
        marks = np.concatenate([np.delete(joints, j, axis=0), strokes])
        # text over a bone still reads; text over text does not
        cost = overlap_areas(boxes, marks).sum(axis=1)
        if placed:
            cost += 8 * overlap_areas(boxes, np.array(placed)).sum(axis=1)
        inside = np.clip(np.minimum(boxes[:, 2:], frame[2:]) - np.maximum(boxes[:, :2], frame[:2]), 0, None).prod(axis=1)
        cost += (w * (ascent + descent) - inside) * 16                  # what falls off the image counts most
        best = int(np.argmin(cost))                                    # the first of the cheapest
        placed.append(boxes[best])
        spots.append(candidates[best])
    return spots


def overlap_areas(boxes: np.ndarray, others: np.ndarray) -> np.ndarray:
    """Areas (len(boxes), len(others)) shared by boxes (x0, y0, x1, y1)."""
    if not len(others):
        return np.zeros((len(boxes), 0))
    w = np.minimum(boxes[:, None, 2], others[None, :, 2]) - np.maximum(boxes[:, None, 0], others[None, :, 0])
    h = np.minimum(boxes[:, None, 3], others[None, :, 3]) - np.maximum(boxes[:, None, 1], others[None, :, 1])
    return np.clip(w, 0, None) * np.clip(h, 0, None)
