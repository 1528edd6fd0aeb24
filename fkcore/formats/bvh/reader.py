"""Reading BVH: HIERARCHY (ROOTs, JOINTs, End Sites, OFFSET, CHANNELS) into
a Skeleton, MOTION into the scene's default angle set.

A joint with channels ``C1 ... Cn`` is, in column-vector terms,
``world = parent . T(offset) . T(positions) . R(first) R(second) R(third)``
(rotations in the listed order about the joint's own axes, each applied to
the axes the ones before it left). In fk's row vectors that is
``Local = R(third) R(second) R(first) T(positions) T(offset)``: fk's
``Channels(rotate=<the rotation letters reversed>, translate=<the position
letters as listed>)`` with ``Rest = T(offset)``. So a joint's fk values are
its rotations last-listed first, then its positions in the file's order.

Every count and number is checked before it is used; a problem is one
InputError naming the file and the line.
"""

from __future__ import annotations

import math
import re
import types

import numpy as np

from ...errors import InputError
from ...files import read_input
from ...limits import check
from ...scene import Scene
from ...skeleton import Channels, JointSpec, Skeleton, counted
from .state import BvhState

CHANNEL_NAMES = {f"{axis}{kind}": (kind, axis.lower()) for axis in "XYZ" for kind in ("position", "rotation")}
_CHANNELS_FOLDED = {name.lower(): name for name in CHANNEL_NAMES}
# A number, unambiguously: ``\d+\.?\d*`` splits a run of digits between its two
# ``\d`` in as many ways as it has digits, and a 30,000-digit word that is no
# number took 15 s to refuse (53 s in a MOTION row): the fraction is
# ``(?:\.\d*)?``, so a run of digits matches one way only. ASCII: ``\d`` of a
# str pattern is every script's digits, which float() reads ("\u0663\u0660"
# is 30), and a BVH number is a plain decimal.
_NUMBER_PATTERN = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_NUMBER = re.compile(_NUMBER_PATTERN, re.ASCII)
_ROW = re.compile(r"[ \t]*(?:" + _NUMBER_PATTERN + r"(?:[ \t]+|[ \t]*$))*", re.ASCII)
_TOKEN = re.compile(r"[{}]|[^\s{}]+")
MAX_DEPTH = 10_000            # nesting of JOINT blocks (a chain deeper than this is refused)


def _cut(text: str, width: int = 80) -> str:
    """``text`` cut to ``width`` characters for a message: a word or a name
    may be the whole of a huge line, and the message is one line to read."""
    return text if len(text) <= width else text[: width - 3] + "..."


def _q(text: str) -> str:
    """``text`` quoted (repr) and cut for a message."""
    return _cut(repr(text))


def read(path) -> Scene:
    source = str(path)
    data = read_input(path, what="a BVH file")
    if data.startswith(b"\xef\xbb\xbf"):      # a UTF-8 byte order mark, which fk's other text readers skip too
        data = data[3:]
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data[:err.start].count(b"\n") + 1
        raise InputError(f"line {line}: not UTF-8 text", source) from None
    return parse(text, source)


def parse(text: str, source: str) -> Scene:
    lines = text.splitlines()
    reader = _Hierarchy(lines, source)
    joints, columns = reader.read()
    skeleton = Skeleton.from_joints(joints, source)
    by_name = {joint.name: cols for joint, cols in zip(joints, columns)}
    columns = [by_name[name] for name in skeleton.names]
    frames, frame_time = _motion(lines, reader.next_line, columns, skeleton, source)
    channels = {name: tuple(names) for name, names in reader.channels.items()}
    times = np.arange(frames.shape[0]) * frame_time if frames.shape[0] else None
    state = BvhState(frames=frames, frame_time=frame_time, channels=channels, end_sites=tuple(reader.end_sites))
    return Scene(skeleton=skeleton, source=source, format="bvh", name=skeleton.names[0], up_axis="y",
                 default_times=times, state=state)


class _Hierarchy:
    """The HIERARCHY block, token by token, with the line of each."""

    def __init__(self, lines, source):
        self.lines = lines
        self.source = source
        self._stream = self._tokens()   # one token ahead, never a list (a file may hold millions)
        self.ahead = next(self._stream, None)
        self.next_line = 0             # the MOTION line's number: the index of the line after it
        self.channels: dict[str, list[str]] = {}
        self.end_sites: list[str] = []
        self.names: dict[str, int] = {}
        self.n_columns = 0             # MOTION columns so far

    def _tokens(self):
        for number, line in enumerate(self.lines, 1):
            words = _TOKEN.findall(line)
            if words and words[0] == "MOTION":
                yield "MOTION", number
                return
            for word in words:
                yield word, number

    def fail(self, message, line=None):
        if line is None:
            line = self.ahead[1] if self.ahead is not None else len(self.lines)
        raise InputError(f"line {line}: {message}", self.source)

    def peek(self):
        return self.ahead[0] if self.ahead is not None else None

    def peek_line(self):
        return self.ahead[1] if self.ahead is not None else None

    def take(self, what):
        if self.ahead is None:
            self.fail(f"the file ends where {what} was expected")
        token = self.ahead
        self.ahead = next(self._stream, None)
        return token

    def expect(self, word):
        token, line = self.take(f"'{word}'")
        if token != word:
            self.fail(f"expected '{word}', found {_q(token)}", line)
        return line

    def number(self, what):
        token, line = self.take(what)
        if not _NUMBER.fullmatch(token):
            self.fail(f"{what}: not a number: {_q(token)}", line)
        value = float(token)
        if not math.isfinite(value):
            self.fail(f"{what}: {_q(token)} is not finite", line)
        return value

    def read(self):
        word, line = self.take("HIERARCHY")
        if word != "HIERARCHY":
            self.fail(f"a BVH file starts with HIERARCHY, found {_q(word)}", line)
        joints: list[JointSpec] = []
        columns: list[list[int]] = []       # per joint: the MOTION columns of its fk values
        while self.peek() == "ROOT":
            self._joint(joints, columns)
        if not joints:
            token = self.peek()
            self.fail("expected ROOT" + ("" if token is None else f", found {_q(token)}"))
        if self.peek() != "MOTION":
            token = self.peek()
            self.fail("expected ROOT or MOTION" + (" (the file ends before its MOTION)" if token is None
                                                    else f", found {_q(token)}"))
        self.next_line = self.peek_line()
        return joints, columns

    def _name(self, keyword_line):
        parts = []
        while self.peek_line() == keyword_line and self.peek() != "{":
            parts.append(self.take("a name")[0])
        if not parts:
            self.fail("a joint needs a name", keyword_line)
        return " ".join(parts)

    def _add_name(self, name, line):
        if name in self.names:
            self.fail(f"joint {_q(name)}: duplicate name (first on line {self.names[name]})", line)
        self.names[name] = line
        check("elements", len(self.names), "joints", self.source)

    def _joint(self, joints, columns):
        """One ROOT with everything inside it, walked with a stack (no
        recursion: nesting is hostile)."""
        stack = []                  # names of the open joints
        _, line = self.take("ROOT")
        self._open(None, line, joints, columns, stack)
        while stack:
            word, line = self.take("'}' closing a joint")
            if word == "}":
                stack.pop()
            elif word == "JOINT":
                if len(stack) >= MAX_DEPTH:
                    self.fail(f"joints nest deeper than {MAX_DEPTH:,} levels", line)
                self._open(stack[-1], line, joints, columns, stack)
            elif word == "End":
                self._end_site(stack[-1], line, joints, columns)
            elif word in ("ROOT", "MOTION"):
                self.fail(f"{word} inside joint {_q(stack[-1])}: a '}}' is missing", line)
            elif word in ("OFFSET", "CHANNELS"):
                self.fail(f"joint {_q(stack[-1])}: a second {word}", line)
            else:
                self.fail(f"joint {_q(stack[-1])}: unexpected {_q(word)} (expected JOINT, End Site or '}}')", line)

    def _open(self, parent, line, joints, columns, stack):
        """The joint whose ROOT or JOINT keyword is on ``line``, up to its
        children."""
        name = self._name(line)
        self._add_name(name, line)
        self.expect("{")
        self.expect_word("OFFSET", name)
        offset = [self.number(f"joint {_q(name)}: OFFSET") for _ in range(3)]
        names: list[str] = []
        if self.peek() == "CHANNELS":
            _, cline = self.take("CHANNELS")
            count = self.number(f"joint {_q(name)}: the CHANNELS count")
            if count != int(count) or not 0 <= count <= 6:
                self.fail(f"joint {_q(name)}: CHANNELS count must be a whole number from 0 to 6, got {count:g}", cline)
            for _ in range(int(count)):
                word, wline = self.take(f"joint {_q(name)}: a channel name")
                known = _CHANNELS_FOLDED.get(word.lower())
                if known is None:
                    self.fail(f"joint {_q(name)}: unknown channel {_q(word)} (BVH channels are Xposition, Yposition, "
                              "Zposition, Xrotation, Yrotation, Zrotation)", wline)
                if known in names:
                    self.fail(f"joint {_q(name)}: channel {known} listed twice", wline)
                names.append(known)
            if self.peek_line() == cline and self.peek() not in ("}", "{"):
                self.fail(f"joint {_q(name)}: CHANNELS {int(count)} is followed by more names than it counts",
                          cline)
        rotations = [i for i, n in enumerate(names) if CHANNEL_NAMES[n][0] == "rotation"]
        positions = [i for i, n in enumerate(names) if CHANNEL_NAMES[n][0] == "position"]
        rotate = "".join(CHANNEL_NAMES[names[i]][1] for i in reversed(rotations)) or None
        translate = "".join(CHANNEL_NAMES[names[i]][1] for i in positions) or None
        start = self.n_columns
        self.n_columns += len(names)
        columns.append([start + i for i in list(reversed(rotations)) + positions])
        rest = np.eye(4)
        rest[3, :3] = offset
        joints.append(JointSpec(name, parent, rest, Channels(rotate, translate)))
        self.channels[name] = names
        stack.append(name)

    def expect_word(self, word, name):
        token, line = self.take(word)
        if token != word:
            self.fail(f"joint {_q(name)}: expected {word}, found {_q(token)}", line)

    def _end_site(self, parent, line, joints, columns):
        word, wline = self.take("'Site'")
        if word != "Site":
            self.fail(f"expected 'End Site', found 'End {word}'", wline)
        name = f"{parent}_end"
        self._add_name(name, line)
        self.expect("{")
        self.expect_word("OFFSET", name)
        offset = [self.number(f"{_cut(parent)}'s End Site: OFFSET") for _ in range(3)]
        word, cline = self.take("'}' closing an End Site")
        if word != "}":
            self.fail(f"{_cut(parent)}'s End Site holds only an OFFSET (found {_q(word)}; a '}}' is missing?)", cline)
        rest = np.eye(4)
        rest[3, :3] = offset
        joints.append(JointSpec(name, parent, rest, Channels()))
        columns.append([])
        self.channels[name] = []
        self.end_sites.append(name)


def _motion(lines, motion_line, columns, skeleton, source):
    """The MOTION rows as fk values (F, n_values), and the frame time."""
    n_columns = sum(len(c) for c in columns)
    at = motion_line           # index of the line after MOTION

    def fail(message, line):
        raise InputError(f"line {line}: {message}", source)

    def header(label):
        nonlocal at
        while at < len(lines) and not lines[at].strip():
            at += 1
        if at >= len(lines):
            fail(f"the file ends before '{label}'", len(lines))
        line = lines[at].strip()
        at += 1
        if not line.startswith(label):
            fail(f"expected '{label} N', found {line[:40]!r}", at)
        value = line[len(label):].strip()
        if not _NUMBER.fullmatch(value):
            fail(f"'{label}' needs a number, got {value[:40]!r}", at)
        return float(value), at

    count, line = header("Frames:")
    if not math.isfinite(count) or count != int(count) or count < 0:
        fail(f"Frames: must be a whole number of at least 0, got {count:g}", line)
    check("frames", int(count), f"line {line}: Frames: {count:,.0f}", source)
    n_frames = int(count)
    check("elements", n_frames * max(n_columns, 1), f"line {line}: {n_frames:,} frames x {n_columns:,} channels",
          source)
    frame_time, line = header("Frame Time:")
    if not (math.isfinite(frame_time) and frame_time > 0):
        fail(f"Frame Time: must be a positive number, got {frame_time:g}", line)
    if not math.isfinite(max(n_frames - 1, 0) * frame_time):     # the last frame's time (1e308 s x 2 is inf)
        fail(f"Frame Time: {frame_time:g} s x {n_frames - 1:,} frames: the last frame's time is not finite", line)
    if not math.isfinite(1.0 / frame_time):          # the file's frame rate (what convert writes at)
        fail(f"Frame Time: {frame_time:g} s is too short: its frame rate (1 / Frame Time) is not finite", line)
    if n_frames > len(lines) - at:             # before allocating: a row takes a line
        fail(f"the MOTION has {counted(len(lines) - at, 'line')}; Frames: says {n_frames:,}", len(lines))
    table = np.empty((n_frames, n_columns))
    k = 0
    while k < n_frames:
        if at >= len(lines):
            fail(f"the MOTION has {k:,} rows; Frames: says {n_frames:,}", len(lines))
        text = lines[at]
        at += 1
        if not text.strip():
            continue
        words = text.split()
        if len(words) != n_columns:
            fail(f"frame {k}: {len(words):,} values; the hierarchy has {n_columns:,} channels", at)
        if not _ROW.fullmatch(text):
            bad = next((w for w in words if not _NUMBER.fullmatch(w)), words[0])
            fail(f"frame {k}: not a number: {bad[:40]!r}", at)
        row = np.array(words, dtype=np.float64)
        if not np.all(np.isfinite(row)):
            fail(f"frame {k}: a value overflows", at)
        table[k] = row
        k += 1
    for rest in range(at, len(lines)):
        if lines[rest].strip():
            fail(f"more MOTION rows than Frames: {n_frames:,} says", rest + 1)
    order = [c for j in range(skeleton.n_joints) for c in columns[j]]
    frames = table[:, order] if order else np.zeros((n_frames, 0))
    frames[:, skeleton.value_is_angle] *= math.pi / 180.0
    return frames, frame_time


def motion_poses(scene, times, fps):
    """The file's frames at ``times`` (seconds) or at ``fps``, or all of
    them when neither is asked for; None when the file has no frames. A time
    between two frames gives the earlier one (each frame holds until the
    next); times before the first or after the last give those."""
    from ...limits import check_posing
    from ...poses import Poses
    from ...sampling import sample_times

    state = scene.state
    n_frames = state.frames.shape[0]
    if n_frames == 0:
        return None
    if not times and fps is None:
        index = np.arange(n_frames)
        t = index * state.frame_time
    else:
        duration = (n_frames - 1) * state.frame_time
        span = types.SimpleNamespace(start=0.0, end=duration, duration=duration)
        t = sample_times(span, times, fps)
        index = np.clip(np.floor(t / state.frame_time + 1e-6), 0, n_frames - 1).astype(np.int64)
    check_posing(len(t), scene.skeleton.n_joints, scene.source)
    return Poses(state.frames[index].copy(), np.asarray(t, dtype=np.float64))
