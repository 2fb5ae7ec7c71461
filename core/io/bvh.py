"""BVH motion capture: read, write, and evaluate the skeleton it describes.

A BVH file has a HIERARCHY (one ROOT, nested JOINTs, End Sites; each joint an OFFSET from its
parent and a CHANNELS line) and a MOTION block (``Frames:``, ``Frame Time:``, then one line
per frame holding every joint's channel values in hierarchy order).  Rotations are degrees;
the rotation of a joint is the product of its rotation channels in the order listed
(``Zrotation Xrotation Yrotation`` means ``Rz @ Rx @ Ry``).  The file's own
axes and units are kept as they are: converting them is the retargeter's job.

Position channels, where a joint has them, replace its OFFSET (so the root's position
channels are its position in the file's world; a root OFFSET is used only when the root has
no position channels).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig import quaternion as quat
from scanrig.arrays import readonly
from scanrig.errors import ExportError, MotionError, ScanFileNotFound
from scanrig.io.atomic import atomic_write_text
from scanrig.skeleton_def import BONE_TAIL, JOINT_NAMES, JOINT_PARENT_INDEX

__all__ = ["CHANNEL_NAMES", "BVHMotion", "parse_bvh", "read_bvh", "format_bvh", "write_bvh",
           "skeleton_motion"]

#: the six channel names, in their canonical spelling
CHANNEL_NAMES: tuple[str, ...] = ("Xposition", "Yposition", "Zposition",
                                  "Xrotation", "Yrotation", "Zrotation")
_CANONICAL = {c.lower(): c for c in CHANNEL_NAMES}
_MAX_DEPTH = 256


@dataclass(frozen=True)
class BVHMotion:
    """A parsed BVH file.

    The arrays are stored read-only; channel names are stored in their canonical spelling.

    Parameters
    ----------
    names : (J,) tuple of str
        Joint names, in hierarchy (depth-first) order; unique.
    parents : (J,) int64
        Parent index, -1 for the root (joint 0); ``parents[j] < j``.
    offsets : (J, 3) float64
        Each joint's offset from its parent, file units.
    channels : (J,) tuple of tuple of str
        Each joint's channel names in file order, e.g. ("Zrotation", "Xrotation",
        "Yrotation"); any case on input.
    end_site_parents : (E,) int64
        The joint each End Site hangs from.
    end_site_offsets : (E, 3) float64
        Each End Site's offset from that joint.
    frame_time : float
        Seconds per frame (> 0).
    frames : (F, C) float64
        Channel values, C = the total channel count.

    Raises
    ------
    MotionError
        When the parts do not fit together: counts that differ, joints out of hierarchy
        order, repeated names, End Sites out of range, an unknown or repeated channel, a
        frame time that is not positive, or a non-finite number.
    """
    names: tuple
    parents: NDArray[np.int64]
    offsets: NDArray[np.float64]
    channels: tuple
    end_site_parents: NDArray[np.int64]
    end_site_offsets: NDArray[np.float64]
    frame_time: float
    frames: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(str(n) for n in self.names))
        object.__setattr__(self, "channels", tuple(tuple(_canonical_channel(c) for c in ch)
                                                   for ch in self.channels))
        object.__setattr__(self, "parents", readonly(self.parents, np.int64).reshape(-1))
        object.__setattr__(self, "offsets", readonly(self.offsets, np.float64).reshape(-1, 3))
        object.__setattr__(self, "end_site_parents",
                           readonly(self.end_site_parents, np.int64).reshape(-1))
        object.__setattr__(self, "end_site_offsets",
                           readonly(self.end_site_offsets, np.float64).reshape(-1, 3))
        object.__setattr__(self, "frame_time", float(self.frame_time))
        n = len(self.names)
        c = sum(len(ch) for ch in self.channels)
        object.__setattr__(self, "frames", readonly(self.frames, np.float64).reshape(-1, c))
        if not (len(self.parents) == len(self.offsets) == len(self.channels) == n) or n == 0:
            raise MotionError(f"a BVH motion needs one parent, offset and channel list per "
                              f"joint: got {n} names, {len(self.parents)} parents, "
                              f"{len(self.offsets)} offsets, {len(self.channels)} channel lists")
        if self.parents[0] != -1 or np.any(self.parents[1:] < 0) or np.any(
                self.parents[1:] >= np.arange(1, n)):
            raise MotionError("BVH joints must be in hierarchy order: joint 0 is the root "
                              f"(parent -1) and every other parent comes earlier; got "
                              f"parents {self.parents.tolist()}")
        if len(set(self.names)) != n:
            raise MotionError("BVH joint names must be unique")
        if len(self.end_site_parents) != len(self.end_site_offsets) or np.any(
                (self.end_site_parents < 0) | (self.end_site_parents >= n)):
            raise MotionError("every End Site needs a parent joint index in range and an offset")
        for name, ch in zip(self.names, self.channels):
            _check_channel_set(ch, f"joint {name!r}")
        if not (np.isfinite(self.frame_time) and self.frame_time > 0):
            raise MotionError(f"frame time must be a positive number of seconds, "
                              f"got {self.frame_time}")
        if not np.all(np.isfinite(self.frames)) or not np.all(np.isfinite(self.offsets)):
            raise MotionError("BVH offsets and frames must be finite numbers")

    # ----------------------------------------------------------------- layout
    @property
    def n_joints(self) -> int:
        """J, the number of joints."""
        return len(self.names)

    @property
    def n_frames(self) -> int:
        """F, the number of frames."""
        return int(self.frames.shape[0])

    @property
    def n_channels(self) -> int:
        """C, the number of channels per frame."""
        return int(self.frames.shape[1])

    @property
    def fps(self) -> float:
        """Frames per second."""
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return max(self.n_frames - 1, 0) * self.frame_time

    @property
    def channel_start(self) -> NDArray[np.int64]:
        """(J,) int64: column of each joint's first channel in ``frames``."""
        sizes = np.array([len(ch) for ch in self.channels], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)

    def index(self, name: str) -> int:
        """The index of a joint.

        Parameters
        ----------
        name : str
            The joint's name.

        Returns
        -------
        int
            Its index in :attr:`names`.

        Raises
        ------
        MotionError
            If there is no joint of that name.
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise MotionError(f"the BVH has no joint {name!r}; its joints are "
                              f"{', '.join(self.names)}") from None

    def children(self, joint: int) -> tuple[int, ...]:
        """The children of a joint.

        Parameters
        ----------
        joint : int
            A joint index.

        Returns
        -------
        tuple of int
            The indices of the joints whose parent it is, in index order.
        """
        return tuple(int(i) for i in np.flatnonzero(self.parents == joint))

    def rotation_order(self, joint: int) -> str:
        """A joint's rotation axes in CHANNELS order.

        Parameters
        ----------
        joint : int
            A joint index.

        Returns
        -------
        str
            E.g. ``"ZXY"``; ``""`` if it has no rotation channels.
        """
        return "".join(c[0] for c in self.channels[joint] if c.endswith("rotation"))

    # ------------------------------------------------------------- evaluation
    def local_rotations(self) -> NDArray[np.float64]:
        """Each joint's rotation in its parent's frame, per frame.

        Returns
        -------
        (F, J, 4) float64
            Unit quaternions (x, y, z, w), honouring each joint's own rotation order
            (identity for a joint with no rotation channels).
        """
        out = np.tile(quat.IDENTITY, (self.n_frames, self.n_joints, 1))
        start = self.channel_start
        for j, ch in enumerate(self.channels):
            cols = [start[j] + i for i, c in enumerate(ch) if c.endswith("rotation")]
            if cols:
                out[:, j] = quat.from_euler(self.frames[:, cols], self.rotation_order(j))
        return out

    def local_translations(self) -> NDArray[np.float64]:
        """Each joint's position in its parent's frame, per frame.

        Returns
        -------
        (F, J, 3) float64
            Its OFFSET, or its position channels where it has them; file units.
        """
        out = np.tile(self.offsets, (self.n_frames, 1, 1))
        start = self.channel_start
        for j, ch in enumerate(self.channels):
            for i, c in enumerate(ch):
                if c.endswith("position"):
                    out[:, j, "XYZ".index(c[0])] = self.frames[:, start[j] + i]
        return out

    def root_positions(self) -> NDArray[np.float64]:
        """The root joint's position per frame.

        Returns
        -------
        (F, 3) float64
            In the file's world, file units.
        """
        return self.local_translations()[:, 0]

    def forward_kinematics(self, *, rest: bool = False
                           ) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                      NDArray[np.float64]]:
        """World rotations and positions of every joint.

        Parameters
        ----------
        rest : bool
            If True, evaluate the rest pose (every rotation identity, offsets only) as a
            single frame.

        Returns
        -------
        rotations : (F, J, 4) float64
            Each joint's world rotation, unit quaternions (x, y, z, w).
        positions : (F, J, 3) float64
            Each joint's world position.
        end_positions : (F, E, 3) float64
            Each End Site's world position.
            All in the file's axes and units (F = 1 with ``rest``).
        """
        if rest:
            local_r = np.tile(quat.IDENTITY, (1, self.n_joints, 1))
            local_t = self.offsets[None].copy()
        else:
            local_r = self.local_rotations()
            local_t = self.local_translations()
        f = local_r.shape[0]
        rot = np.empty_like(local_r)
        pos = np.empty((f, self.n_joints, 3))
        for j in range(self.n_joints):
            p = self.parents[j]
            if p < 0:
                rot[:, j] = local_r[:, j]
                pos[:, j] = local_t[:, j]
            else:
                rot[:, j] = quat.multiply(rot[:, p], local_r[:, j])
                pos[:, j] = pos[:, p] + quat.rotate(rot[:, p], local_t[:, j])
        ends = np.empty((f, len(self.end_site_parents), 3))
        for e, (p, off) in enumerate(zip(self.end_site_parents, self.end_site_offsets)):
            ends[:, e] = pos[:, p] + quat.rotate(rot[:, p], off)
        return rot, pos, ends


def _canonical_channel(c: str) -> str:
    try:
        return _CANONICAL[str(c).lower()]
    except KeyError:
        raise MotionError(f"unknown BVH channel {c!r}: expected one of "
                          f"{', '.join(CHANNEL_NAMES)}") from None


def _check_channel_set(ch: tuple, where: str) -> None:
    if len(set(ch)) != len(ch):
        raise MotionError(f"{where}: a channel appears twice in {' '.join(ch)}")
    rot = sum(c.endswith("rotation") for c in ch)
    pos = len(ch) - rot
    if rot not in (0, 3) or pos not in (0, 3):
        raise MotionError(f"{where}: expected 3 rotation channels, optionally with 3 position "
                          f"channels, got {' '.join(ch) or 'none'}")


# ====================================================================== reading
class _Tokens:
    """Header tokens with their line numbers; braces are tokens of their own."""

    def __init__(self, lines: list[str], source: str) -> None:
        self.items: list[tuple[str, int]] = []
        for number, line in enumerate(lines, start=1):
            for tok in line.replace("{", " { ").replace("}", " } ").split():
                self.items.append((tok, number))
        self.pos = 0
        self.source = source
        self.last_line = len(lines)

    def error(self, line: int, message: str) -> MotionError:
        return MotionError(f"{self.source}: line {line}: {message}")

    def peek(self) -> tuple[str, int] | None:
        return self.items[self.pos] if self.pos < len(self.items) else None

    def next(self, expected: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(self.last_line, f"unexpected end of file: expected {expected}")
        item = self.items[self.pos]
        self.pos += 1
        return item

    def expect(self, word: str, expected: str | None = None) -> int:
        tok, line = self.next(expected or repr(word))
        if tok != word:
            raise self.error(line, f"expected {expected or repr(word)}, got {tok!r}")
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            raise self.error(line, f"expected {what}, got {tok!r}") from None
        if not np.isfinite(v):
            raise self.error(line, f"expected {what}, got {tok!r}")
        return v

    def rest_of_line(self, line: int) -> list[str]:
        out = []
        while self.pos < len(self.items) and self.items[self.pos][1] == line \
                and self.items[self.pos][0] != "{":
            out.append(self.items[self.pos][0])
            self.pos += 1
        return out


class _Hierarchy:
    def __init__(self) -> None:
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[tuple[float, float, float]] = []
        self.channels: list[tuple[str, ...]] = []
        self.end_parents: list[int] = []
        self.end_offsets: list[tuple[float, float, float]] = []
        self.name_lines: dict[str, int] = {}


def _parse_offset(tok: _Tokens) -> tuple[float, float, float]:
    return tuple(tok.number(f"OFFSET {axis} (a number)") for axis in "xyz")  # type: ignore


def _parse_joint(tok: _Tokens, h: _Hierarchy, keyword_line: int, parent: int, depth: int) -> None:
    name_parts = tok.rest_of_line(keyword_line)
    if not name_parts:
        raise tok.error(keyword_line, "expected a joint name after ROOT/JOINT")
    name = " ".join(name_parts)
    if name in h.name_lines:
        raise tok.error(keyword_line, f"joint name {name!r} already used at line "
                                      f"{h.name_lines[name]}: expected unique joint names")
    if depth > _MAX_DEPTH:
        raise tok.error(keyword_line, f"hierarchy deeper than {_MAX_DEPTH} joints")
    h.name_lines[name] = keyword_line
    index = len(h.names)
    h.names.append(name)
    h.parents.append(parent)
    h.offsets.append((0.0, 0.0, 0.0))
    h.channels.append(())
    tok.expect("{", f"'{{' to open joint {name!r}")
    seen_offset = seen_channels = False
    while True:
        word, line = tok.next(f"OFFSET, CHANNELS, JOINT, End Site or '}}' in joint {name!r}")
        if word == "OFFSET":
            if seen_offset:
                raise tok.error(line, f"second OFFSET in joint {name!r}")
            h.offsets[index] = _parse_offset(tok)
            seen_offset = True
        elif word == "CHANNELS":
            if seen_channels:
                raise tok.error(line, f"second CHANNELS in joint {name!r}")
            h.channels[index] = _parse_channels(tok, line, name)
            seen_channels = True
        elif word == "JOINT":
            _parse_joint(tok, h, line, index, depth + 1)
        elif word == "End":
            tok.expect("Site", "'Site' after 'End'")
            tok.expect("{", "'{' to open the End Site")
            tok.expect("OFFSET", "OFFSET in the End Site")
            h.end_offsets.append(_parse_offset(tok))
            h.end_parents.append(index)
            tok.expect("}", "'}' to close the End Site")
        elif word == "}":
            if not seen_offset:
                raise tok.error(line, f"joint {name!r} has no OFFSET: expected OFFSET x y z")
            return
        else:
            raise tok.error(line, f"unknown keyword {word!r} in joint {name!r}: expected "
                                  "OFFSET, CHANNELS, JOINT, End Site or '}'")


def _parse_channels(tok: _Tokens, line: int, name: str) -> tuple[str, ...]:
    count_tok, count_line = tok.next("a channel count after CHANNELS")
    try:
        count = int(count_tok)
    except ValueError:
        raise tok.error(count_line, f"expected a channel count (3 or 6) after CHANNELS, "
                                    f"got {count_tok!r}") from None
    if count not in (3, 6):
        raise tok.error(count_line, f"expected a channel count of 3 or 6 in joint {name!r}, "
                                    f"got {count}")
    out = []
    for i in range(count):
        c, cline = tok.next(f"{count} channel names after CHANNELS {count}")
        canon = _CANONICAL.get(c.lower())
        if canon is None:
            raise tok.error(cline, f"expected {count} channel names after CHANNELS {count} "
                                   f"(got {i}), then {c!r}: channel names are "
                                   f"{', '.join(CHANNEL_NAMES)}")
        out.append(canon)
    try:
        _check_channel_set(tuple(out), f"joint {name!r}")
    except MotionError as exc:
        raise tok.error(line, str(exc)) from None
    return tuple(out)


_FRAMES = re.compile(r"^\s*Frames\s*:\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^\s*Frame\s+Time\s*:\s*(\S*)\s*$", re.IGNORECASE)


def parse_bvh(text: str, *, name: str = "<string>") -> BVHMotion:
    """Parse BVH text.

    Parameters
    ----------
    text : str
        The whole file (LF, CRLF or CR line ends; tabs or spaces; blank lines anywhere).
    name : str
        What error messages call the source (a file name).

    Returns
    -------
    BVHMotion
        The motion, in the file's own axes and units.

    Raises
    ------
    MotionError
        Naming the line and what was expected.
    """
    lines = text.splitlines()
    motion_at = next((i for i, ln in enumerate(lines) if ln.split()[:1] == ["MOTION"]), None)
    header = lines if motion_at is None else lines[:motion_at]
    tok = _Tokens(header, name)
    first = tok.peek()
    if first is None:
        raise MotionError(f"{name}: line 1: expected HIERARCHY, got an empty file"
                          if motion_at is None else
                          f"{name}: line {motion_at + 1}: expected HIERARCHY before MOTION")
    tok.expect("HIERARCHY")
    h = _Hierarchy()
    root_line = tok.expect("ROOT", "ROOT after HIERARCHY")
    _parse_joint(tok, h, root_line, -1, 0)
    extra = tok.peek()
    if extra is not None:
        what = ("a second ROOT: only one skeleton per file is supported"
                if extra[0] == "ROOT" else f"{extra[0]!r}")
        raise tok.error(extra[1], f"expected MOTION after the hierarchy, got {what}")
    if motion_at is None:
        raise MotionError(f"{name}: line {len(lines)}: expected MOTION after the hierarchy, "
                          "got end of file")
    if lines[motion_at].split() != ["MOTION"]:
        raise MotionError(f"{name}: line {motion_at + 1}: expected MOTION alone on its line, "
                          f"got {lines[motion_at].strip()!r}")
    frames, frame_time = _parse_motion(lines, motion_at + 1, h, name)
    return BVHMotion(names=tuple(h.names), parents=np.array(h.parents, dtype=np.int64),
                     offsets=np.array(h.offsets, dtype=np.float64).reshape(-1, 3),
                     channels=tuple(h.channels),
                     end_site_parents=np.array(h.end_parents, dtype=np.int64),
                     end_site_offsets=np.array(h.end_offsets, dtype=np.float64).reshape(-1, 3),
                     frame_time=frame_time, frames=frames)


def _motion_header(lines: list[str], i: int, pattern: re.Pattern, expected: str,
                   convert, valid, what: str, err) -> tuple[float, int]:
    """Parse one ``Frames:`` / ``Frame Time:`` line at or after line index ``i`` (blank lines
    skipped).  Returns (value, its line index)."""
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i >= len(lines):
        raise err(len(lines), f"unexpected end of file: expected {expected}")
    m = pattern.match(lines[i])
    if not m:
        raise err(i + 1, f"expected {expected}, got {lines[i].strip()!r}")
    try:
        value = convert(m.group(1))
    except ValueError:
        value = None
    if value is None or not valid(value):
        raise err(i + 1, f"expected {what}, got {m.group(1)!r}")
    return value, i


def _parse_motion(lines: list[str], i: int, h: _Hierarchy, name: str
                  ) -> tuple[np.ndarray, float]:
    def err(at: int, message: str) -> MotionError:
        return MotionError(f"{name}: line {at}: {message}")

    n_channels = sum(len(ch) for ch in h.channels)
    if n_channels == 0:
        raise err(i, "the hierarchy declares no channels: expected CHANNELS in the joints")
    n_frames, i = _motion_header(lines, i, _FRAMES, "'Frames: N'", int, lambda v: v >= 0,
                                 "a whole number of frames after 'Frames:'", err)
    frames_line = i + 1
    frame_time, i = _motion_header(lines, i + 1, _FRAME_TIME, "'Frame Time: seconds'", float,
                                   lambda v: bool(np.isfinite(v) and v > 0),
                                   "a positive frame time in seconds", err)
    numbers = [k for k in range(i + 1, len(lines)) if lines[k].strip()]
    rows = [lines[k].split() for k in numbers]
    for k, row in zip(numbers, rows):
        if len(row) != n_channels:
            raise err(k + 1, f"expected {n_channels} channel values per frame (the hierarchy's "
                             f"channel count), got {len(row)}")
    if len(rows) < n_frames:
        last = numbers[-1] + 1 if numbers else i + 1
        raise err(last, f"unexpected end of motion: 'Frames: {n_frames}' (line {frames_line}) "
                        f"declares {n_frames} frames, got {len(rows)}")
    if len(rows) > n_frames:
        raise err(numbers[n_frames] + 1, f"expected end of file after the {n_frames} frames "
                                         f"declared at line {frames_line}, got another frame")
    flat = [t for row in rows for t in row]
    try:
        data = np.array(flat, dtype=np.float64).reshape(n_frames, n_channels)
        bad = not np.all(np.isfinite(data))
    except ValueError:
        bad = True
    if bad:
        for k, row in zip(numbers, rows):
            for t in row:
                try:
                    ok = np.isfinite(float(t))
                except ValueError:
                    ok = False
                if not ok:
                    raise err(k + 1, f"expected a number in the motion data, got {t!r}")
    return data, frame_time


def read_bvh(path: str | os.PathLike) -> BVHMotion:
    """Read a BVH file (UTF-8 or Latin-1 text).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.bvh`` file.

    Returns
    -------
    BVHMotion
        The motion, in the file's own axes and units.

    Raises
    ------
    ScanFileNotFound
        If it does not exist.
    MotionError
        If it is binary or malformed (with the line number).
    """
    p = Path(path)
    if not p.is_file():
        raise ScanFileNotFound(f"motion file not found: {p}")
    raw = p.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    if "\x00" in text:
        raise MotionError(f"{p.name}: expected BVH text, got a binary file")
    return parse_bvh(text, name=p.name)


# ====================================================================== writing
def format_bvh(motion: BVHMotion) -> str:
    """The BVH text of a motion (tabs, LF, 6 decimals).

    Parameters
    ----------
    motion : BVHMotion
        The motion.

    Returns
    -------
    str
        The file's text.  Joints are written depth-first from the root, children in index
        order; the frame columns follow that order.
    """
    children: list[list[int]] = [[] for _ in motion.names]
    for j in range(1, motion.n_joints):
        children[int(motion.parents[j])].append(j)
    ends: list[list[int]] = [[] for _ in motion.names]
    for e, p in enumerate(motion.end_site_parents):
        ends[int(p)].append(e)
    out = ["HIERARCHY"]
    order: list[int] = []

    def fmt3(v) -> str:
        return " ".join(f"{x:.6f}" for x in np.round(v, 6) + 0.0)     # + 0.0: no "-0.000000"

    def write(j: int, depth: int) -> None:
        pad = "\t" * depth
        order.append(j)
        out.append(f"{pad}{'ROOT' if depth == 0 else 'JOINT'} {motion.names[j]}")
        out.append(pad + "{")
        out.append(f"{pad}\tOFFSET {fmt3(motion.offsets[j])}")
        ch = motion.channels[j]
        if ch:
            out.append(f"{pad}\tCHANNELS {len(ch)} {' '.join(ch)}")
        for c in children[j]:
            write(c, depth + 1)
        for e in ends[j]:
            out.append(f"{pad}\tEnd Site")
            out.append(pad + "\t{")
            out.append(f"{pad}\t\tOFFSET {fmt3(motion.end_site_offsets[e])}")
            out.append(pad + "\t}")
        out.append(pad + "}")

    write(0, 0)
    start = motion.channel_start
    cols = np.concatenate([np.arange(start[j], start[j] + len(motion.channels[j]))
                           for j in order]).astype(np.int64)
    data = np.round(motion.frames[:, cols], 6) + 0.0
    out += ["MOTION", f"Frames: {motion.n_frames}", f"Frame Time: {motion.frame_time:.9g}"]
    body = "\n".join(" ".join(row) for row in np.char.mod("%.6f", data).tolist())
    return "\n".join(out) + "\n" + (body + "\n" if body else "")


def write_bvh(path: str | os.PathLike, motion: BVHMotion) -> Path:
    """Write a motion as a BVH file, atomically (the text of :func:`format_bvh`).

    Parameters
    ----------
    path : str or os.PathLike
        The target ``.bvh``.
    motion : BVHMotion
        The motion.

    Returns
    -------
    Path
        The path written.
    """
    p = Path(path)
    atomic_write_text(p, format_bvh(motion))
    return p


def skeleton_motion(joints: ArrayLike, tails: ArrayLike, rotations: ArrayLike,
                    root_translation: ArrayLike, *, frame_time: float,
                    units_per_metre: float = 1.0, rotation_order: str = "ZXY") -> BVHMotion:
    """Motion on scanrig's 19-joint skeleton as a BVHMotion, ready for :func:`write_bvh`.

    Parameters
    ----------
    joints, tails : (19, 3) float64
        Rest joint positions and bone tails, internal frame, metres, in JOINT_NAMES order.
    rotations : (F, 19, 4) float64
        Unit quaternions (x, y, z, w): each joint's rotation relative to the rest pose, in its
        parent's rest frame (rest frames are world-aligned).
    root_translation : (F, 3) float64
        The hips joint's position, metres.
    frame_time : float
        Seconds per frame.
    units_per_metre : float
        File units per metre (1000 for millimetres).
    rotation_order : str
        Euler order of every joint's CHANNELS, a permutation of ``"XYZ"``.

    Returns
    -------
    BVHMotion
        19 joints in JOINT_NAMES order: OFFSET = joint - parent, the root's OFFSET 0 and its
        position channels the hips' position (so readers that add or replace the root OFFSET
        agree), and an End Site at each leaf bone's tail.

    Raises
    ------
    ExportError
        For a rotation order that is not a permutation of XYZ, or a motion with no frames.
    """
    order = rotation_order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ExportError(f"rotation order must be a permutation of XYZ, got {rotation_order!r}")
    rotations = np.asarray(rotations, dtype=np.float64)
    if rotations.ndim != 3 or len(rotations) < 1:
        raise ExportError("the motion has no frames: nothing to write")
    joints, tails = np.asarray(joints, np.float64), np.asarray(tails, np.float64)
    scale = float(units_per_metre)
    parents = np.array(JOINT_PARENT_INDEX)
    from_parent = joints - joints[np.maximum(parents, 0)]
    offsets = np.where((parents >= 0)[:, None], from_parent, 0.0) * scale
    rot_channels = tuple(f"{a}rotation" for a in order)
    channels = tuple((("Xposition", "Yposition", "Zposition") + rot_channels) if p < 0
                     else rot_channels for p in JOINT_PARENT_INDEX)
    leaves = [k for k, n in enumerate(JOINT_NAMES) if BONE_TAIL[n] not in JOINT_NAMES]
    euler = quat.to_euler(rotations, order)                             # (F, 19, 3)
    frames = np.concatenate([np.asarray(root_translation, np.float64) * scale,
                             euler.reshape(len(rotations), -1)], axis=1)
    return BVHMotion(names=JOINT_NAMES, parents=parents, offsets=offsets, channels=channels,
                     end_site_parents=np.array(leaves, dtype=np.int64),
                     end_site_offsets=(tails[leaves] - joints[leaves]) * scale,
                     frame_time=float(frame_time), frames=frames)
