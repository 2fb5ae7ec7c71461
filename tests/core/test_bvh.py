"""BVH reading and writing: the shared real files, hand-made malformed files, fuzzing."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanrig import quaternion as quat
from scanrig.errors import MotionError, ScanFileNotFound
from scanrig.io.bvh import BVHMotion, format_bvh, parse_bvh, read_bvh, write_bvh

SHARED_MOTION = Path(__file__).resolve().parents[2].parent / "shared" / "motion"
SHARED_FILES = sorted(SHARED_MOTION.glob("*.bvh")) if SHARED_MOTION.is_dir() else []
needs_shared = pytest.mark.skipif(
    not SHARED_FILES, reason=f"shared motion files not found at {SHARED_MOTION} "
                             "(../shared is absent in this checkout)")

TINY = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 2 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 1 0
\t\t}
\t}
\tJOINT LeftLeg
\t{
\t\tOFFSET 1 -3 0
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -3 0
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.04
1 2 3 0 0 0 0 0 0 0 0 0
1.5 2 3 90 0 0 0 0 0 45 0 0
2 2 3 0 90 0 10 20 30 0 0 90
"""


def _header_counts(text: str) -> tuple[int, int, float]:
    """Joint count, frame count and frame time read straight from the header text."""
    joints = len(re.findall(r"^\s*(?:ROOT|JOINT)\s", text, flags=re.MULTILINE))
    frames = int(re.search(r"^\s*Frames:\s*(\d+)", text, flags=re.MULTILINE).group(1))
    frame_time = float(re.search(r"^\s*Frame Time:\s*(\S+)", text, flags=re.MULTILINE).group(1))
    return joints, frames, frame_time


# ------------------------------------------------------------------ the shared files
@needs_shared
@pytest.mark.parametrize("path", SHARED_FILES, ids=lambda p: p.name)
def test_shared_files_match_their_headers(path: Path) -> None:
    text = path.read_text()
    joints, frames, frame_time = _header_counts(text)
    m = read_bvh(path)
    assert m.n_joints == joints
    assert m.n_frames == frames
    assert m.frame_time == pytest.approx(frame_time)
    assert m.frames.shape == (frames, sum(len(c) for c in m.channels))
    assert len(m.end_site_parents) == len(re.findall(r"End Site", text))
    assert m.parents[0] == -1 and np.all(m.parents[1:] < np.arange(1, m.n_joints))
    assert not m.frames.flags.writeable and not m.offsets.flags.writeable


@needs_shared
def test_rotation_orders_follow_each_files_channels() -> None:
    orders = {p.name: {read_bvh(p).rotation_order(j) for j in range(read_bvh(p).n_joints)}
              for p in SHARED_FILES}
    assert orders["accad_swagger_walk.bvh"] == {"ZXY"}
    assert orders["cmu_01_01_jumps.bvh"] == {"ZYX"}
    assert orders["cmu_131_01_walk.bvh"] == {"ZYX", "ZXY"}    # arms use ZXY in that file


@needs_shared
@pytest.mark.parametrize("path", SHARED_FILES, ids=lambda p: p.name)
def test_shared_files_round_trip(path: Path, tmp_path: Path) -> None:
    m = read_bvh(path)
    back = read_bvh(write_bvh(tmp_path / "out.bvh", m))
    assert back.names == m.names and back.channels == m.channels
    np.testing.assert_array_equal(back.parents, m.parents)
    np.testing.assert_allclose(back.offsets, m.offsets, atol=1e-6)
    np.testing.assert_allclose(back.end_site_offsets, m.end_site_offsets, atol=1e-6)
    np.testing.assert_allclose(back.frames, m.frames, atol=1e-6)
    assert back.frame_time == pytest.approx(m.frame_time, rel=1e-8)


# ------------------------------------------------------------------------ semantics
def test_tiny_file_layout_and_values() -> None:
    m = parse_bvh(TINY)
    assert m.names == ("Hips", "Chest", "LeftLeg")
    assert m.parents.tolist() == [-1, 0, 0]
    assert m.channel_start.tolist() == [0, 6, 9]
    assert m.rotation_order(0) == "ZXY" and m.rotation_order(1) == "ZYX"
    np.testing.assert_allclose(m.end_site_offsets, [[0, 1, 0], [0, -3, 0]])
    np.testing.assert_allclose(m.root_positions(), [[1, 2, 3], [1.5, 2, 3], [2, 2, 3]])
    assert m.duration == pytest.approx(0.08)


def test_local_rotations_honour_each_joints_order() -> None:
    m = parse_bvh(TINY)
    q = m.local_rotations()
    # frame 2, root ZXY = (0, 90, 0): 90 degrees about X
    np.testing.assert_allclose(quat.rotate(q[2, 0], [0, 1, 0]), [0, 0, 1], atol=1e-12)
    # frame 2, Chest ZYX = (10, 20, 30): Rz(10) Ry(20) Rx(30)
    def r(axis, deg):
        return quat.from_axis_angle(np.eye(3)[axis], np.radians(deg))
    expected = quat.multiply(quat.multiply(r(2, 10), r(1, 20)), r(0, 30))
    assert abs(np.dot(q[2, 1], expected)) == pytest.approx(1.0)
    # frame 2, LeftLeg XYZ = (0, 0, 90): about Z
    np.testing.assert_allclose(quat.rotate(q[2, 2], [1, 0, 0]), [0, 1, 0], atol=1e-12)


def test_forward_kinematics_places_children() -> None:
    m = parse_bvh(TINY)
    _, pos, ends = m.forward_kinematics()
    # frame 1: root yaw... Zrotation 90 at the root turns the chest's +Y offset to -X
    np.testing.assert_allclose(pos[1, 1], [1.5 - 2, 2, 3], atol=1e-12)
    _, rest, rest_ends = m.forward_kinematics(rest=True)
    np.testing.assert_allclose(rest[0], [[0, 0, 0], [0, 2, 0], [1, -3, 0]])
    np.testing.assert_allclose(rest_ends[0], [[0, 3, 0], [1, -6, 0]])


def test_crlf_tabs_and_blank_lines_parse_alike() -> None:
    messy = "\r\n\r\n".join(TINY.replace("\t", "  \t ").split("\n"))
    a, b = parse_bvh(TINY), parse_bvh(messy)
    assert a.names == b.names
    np.testing.assert_array_equal(a.frames, b.frames)


def test_tiny_round_trip_through_text() -> None:
    m = parse_bvh(TINY)
    back = parse_bvh(format_bvh(m))
    np.testing.assert_allclose(back.frames, m.frames, atol=1e-6)
    assert back.channels == m.channels


def test_write_goes_through_the_atomic_writer(tmp_path: Path, monkeypatch) -> None:
    import scanrig.io.bvh as bvh_module
    calls = []
    real = bvh_module.atomic_write_text
    monkeypatch.setattr(bvh_module, "atomic_write_text",
                        lambda path, text: (calls.append(Path(path)), real(path, text)))
    target = tmp_path / "m.bvh"
    target.write_text("old")
    write_bvh(target, parse_bvh(TINY))
    assert calls == [target]
    assert parse_bvh(target.read_text()).n_frames == 3
    assert [p.name for p in tmp_path.iterdir()] == ["m.bvh"]     # no temporary file left


def test_missing_file() -> None:
    with pytest.raises(ScanFileNotFound, match="not found"):
        read_bvh("/nonexistent/walk.bvh")


def test_inconsistent_value_is_refused() -> None:
    m = parse_bvh(TINY)
    with pytest.raises(MotionError, match="hierarchy order"):
        BVHMotion(names=m.names, parents=[-1, 2, 0], offsets=m.offsets, channels=m.channels,
                  end_site_parents=m.end_site_parents, end_site_offsets=m.end_site_offsets,
                  frame_time=m.frame_time, frames=m.frames)


# ------------------------------------------------------------------------ malformed
def _lines_replace(old: str, new: str, count: int = 1) -> str:
    assert old in TINY
    return TINY.replace(old, new, count)


MALFORMED = {
    "empty": ("", r"line 1: expected HIERARCHY"),
    "truncated_in_hierarchy": (TINY[:TINY.index("JOINT LeftLeg")], r"line \d+: unexpected end"),
    "truncated_in_motion": (TINY[:TINY.rindex("2 2 3")], r"line \d+: unexpected end of motion"),
    "missing_motion": (TINY[:TINY.index("MOTION")], r"line \d+: expected MOTION"),
    "wrong_channel_count": (_lines_replace("CHANNELS 3 Zrotation Yrotation Xrotation",
                                           "CHANNELS 3 Zrotation Yrotation"),
                            r"line 10: expected 3 channel names after CHANNELS 3 \(got 2\), then 'End'"),
    "channel_count_4": (_lines_replace("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"),
                        r"line 9: expected a channel count of 3 or 6"),
    "unknown_channel": (_lines_replace("Xrotation Yrotation Zrotation",
                                       "Xrotation Yrotation Wrotation"),
                        r"line 18: expected 3 channel names"),
    "unknown_keyword": (_lines_replace("\t\tOFFSET 0 2 0", "\t\tOFSET 0 2 0"),
                        r"line 8: unknown keyword 'OFSET'"),
    "non_numeric_offset": (_lines_replace("OFFSET 1 -3 0", "OFFSET 1 x 0"),
                           r"line 17: expected OFFSET y"),
    "non_numeric_motion": (_lines_replace("1.5 2 3 90", "1.5 2 abc 90"),
                           r"line 29: expected a number in the motion data, got 'abc'"),
    "nan_motion": (_lines_replace("1.5 2 3 90", "1.5 2 nan 90"),
                   r"line 29: expected a number"),
    "short_frame_row": (_lines_replace("1.5 2 3 90 0 0 0 0 0 45 0 0", "1.5 2 3 90 0 0 0 0 0"),
                        r"line 29: expected 12 channel values per frame .* got 9"),
    "fewer_frames": (_lines_replace("Frames: 3", "Frames: 5"),
                     r"line 30: unexpected end of motion: 'Frames: 5' \(line 26\) declares 5"),
    "more_frames": (_lines_replace("Frames: 3", "Frames: 2"),
                    r"line 30: expected end of file after the 2 frames"),
    "no_frames_line": (_lines_replace("Frames: 3", "Framez 3"), r"line 26: expected 'Frames: N'"),
    "bad_frame_time": (_lines_replace("Frame Time: 0.04", "Frame Time: -1"),
                       r"line 27: expected a positive frame time"),
    "missing_frame_time": (_lines_replace("Frame Time: 0.04\n", ""),
                           r"line 27: expected 'Frame Time: seconds'"),
    "duplicate_name": (_lines_replace("JOINT LeftLeg", "JOINT Chest"),
                       r"line 15: joint name 'Chest' already used at line 6"),
    "no_offset": (_lines_replace("\t\tOFFSET 0 2 0\n", ""), r"line 13: joint 'Chest' has no OFFSET"),
    "second_root": (_lines_replace("MOTION", "ROOT Other\n{\nOFFSET 0 0 0\n}\nMOTION"),
                    r"line 25: expected MOTION after the hierarchy, got a second ROOT"),
    "no_hierarchy_word": (TINY.replace("HIERARCHY\n", ""), r"line 1: expected 'HIERARCHY'"),
    "end_without_site": (_lines_replace("End Site", "End Sight"), r"line 10: expected 'Site'"),
    "binary": ("HIER\x00ARCHY", r"binary|line 1"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_input_names_the_line(case: str) -> None:
    text, pattern = MALFORMED[case]
    with pytest.raises(MotionError, match=pattern) as info:
        parse_bvh(text, name="case.bvh")
    assert str(info.value).startswith("case.bvh: line ")


def test_malformed_file_message_names_the_file(tmp_path: Path) -> None:
    p = tmp_path / "broken.bvh"
    p.write_text(MALFORMED["fewer_frames"][0])
    with pytest.raises(MotionError, match=r"^broken\.bvh: line 30: "):
        read_bvh(p)


# ---------------------------------------------------------------------------- fuzzing
_TOKENS = ["{", "}", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "3", "6", "-1", "x",
           "Xrotation", "Zposition", "MOTION", "Frames:", "Frame", "Time:", "1e400", "nan", ""]


@st.composite
def mutated_bvh(draw) -> str:
    lines = TINY.split("\n")
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["del_line", "dup_line", "swap_token", "del_token",
                                   "ins_token", "truncate"]))
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        if not lines:
            break
        if op == "del_line":
            del lines[i]
        elif op == "dup_line":
            lines.insert(i, lines[i])
        elif op == "truncate":
            text = "\n".join(lines)
            cut = draw(st.integers(0, len(text)))
            lines = text[:cut].split("\n")
        else:
            toks = lines[i].split()
            j = draw(st.integers(0, len(toks)))
            tok = draw(st.sampled_from(_TOKENS))
            if op == "ins_token":
                toks.insert(j, tok)
            elif toks:
                j = min(j, len(toks) - 1)
                if op == "swap_token":
                    toks[j] = tok
                else:
                    del toks[j]
            lines[i] = " ".join(toks)
    return "\n".join(lines)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_bvh())
def test_fuzzed_text_parses_or_raises_motion_error(text: str) -> None:
    try:
        m = parse_bvh(text)
    except MotionError as exc:
        assert "line " in str(exc)
        return
    assert isinstance(m, BVHMotion)
    assert m.frames.shape == (m.n_frames, m.n_channels)
    assert np.all(np.isfinite(m.frames))
