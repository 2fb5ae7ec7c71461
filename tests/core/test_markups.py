"""Slicer Markups (.mrk.json) landmark files: exact round trips, and bad files -> RigFileError."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
from helpers import SHARED_SCANS, skip_without_shared
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanrig.errors import ExportError, RigFileError, ScanFileNotFound
from scanrig.io.markups import SCHEMA, read_markups, write_markups
from scanrig.rig import Landmark
from scanrig.skeleton_def import LANDMARK_NAMES

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
labels = st.text(min_size=1, max_size=12)
landmark_dicts = st.dictionaries(labels, st.tuples(finite, finite, finite), max_size=8)


def _landmarks() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    return {name: rng.normal(scale=500.0, size=3) for name in LANDMARK_NAMES}


def _same(a: dict, b: dict) -> bool:
    return list(a) == list(b) and all(np.array_equal(np.asarray(a[k], float), b[k]) for k in a)


@pytest.mark.parametrize("system", ["LPS", "RAS"])
@pytest.mark.parametrize("units", ["mm", "cm", "m", "um"])
def test_round_trip_is_exact(tmp_path: Path, system: str, units: str) -> None:
    lms = _landmarks()
    path = write_markups(tmp_path / "lm.mrk.json", lms, units=units, coordinate_system=system)
    back = read_markups(path, expect_units=units)
    assert _same(lms, back)
    assert all(v.dtype == np.float64 and v.shape == (3,) for v in back.values())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lms=landmark_dicts, system=st.sampled_from(["LPS", "RAS"]))
def test_round_trip_property(tmp_path: Path, lms: dict, system: str) -> None:
    path = write_markups(tmp_path / "p.mrk.json", lms, coordinate_system=system)
    assert _same(lms, read_markups(path))


def test_layout_matches_slicer(tmp_path: Path) -> None:
    path = write_markups(tmp_path / "lm.mrk.json", {"head_top": [1.0, 2.0, 3.0]}, units="m")
    doc = json.loads(path.read_text())
    assert doc["@schema"] == SCHEMA and doc["@schema"].endswith("markups-schema-v1.0.3.json#")
    (markup,) = doc["markups"]
    assert markup["type"] == "Fiducial" and markup["coordinateSystem"] == "LPS"
    assert markup["coordinateUnits"] == ["m", "UCUM", "meter"]  # the schema's code form
    (point,) = markup["controlPoints"]
    assert point["label"] == "head_top" and point["position"] == [1.0, 2.0, 3.0]
    assert point["positionStatus"] == "defined" and len(point["orientation"]) == 9
    mm = json.loads(write_markups(tmp_path / "mm.mrk.json", {"a": [0, 0, 0]}).read_text())
    assert mm["markups"][0]["coordinateUnits"] == "mm"          # the schema's string enum


def test_ras_file_holds_negated_x_and_y(tmp_path: Path) -> None:
    path = write_markups(tmp_path / "r.mrk.json", {"a": [1.0, 2.0, 3.0]}, coordinate_system="RAS")
    doc = json.loads(path.read_text())
    assert doc["markups"][0]["controlPoints"][0]["position"] == [-1.0, -2.0, 3.0]
    assert np.array_equal(read_markups(path)["a"], [1.0, 2.0, 3.0])


def test_accepts_landmark_objects(tmp_path: Path) -> None:
    path = write_markups(tmp_path / "o.mrk.json", {"crotch": Landmark(np.array([4.0, 5.0, 6.0]))})
    assert np.array_equal(read_markups(path)["crotch"], [4.0, 5.0, 6.0])


def test_reads_slicer_documentation_example(tmp_path: Path) -> None:
    # the minimal example from Slicer's markups documentation (schema v1.0.0, no units)
    text = ('{"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/'
            'Loadable/Markups/Resources/Schema/markups-schema-v1.0.0.json#",\n'
            '"markups": [{"type": "Fiducial", "coordinateSystem": "LPS", "controlPoints": [\n'
            '    { "label": "F-1", "position": [-53.388409961685827, -73.33572796934868, 0.0] },\n'
            '    { "label": "F-2", "position": [49.8682950191571, -88.58955938697324, 0.0] },\n'
            '    { "label": "F-3", "position": [-25.22749042145594, 59.255268199233729, 0.0] }\n'
            ']}]}')
    path = tmp_path / "doc.mrk.json"
    path.write_text(text)
    got = read_markups(path)
    assert list(got) == ["F-1", "F-2", "F-3"]
    assert got["F-2"][1] == -88.58955938697324


def test_skips_points_not_placed_and_other_markup_types(tmp_path: Path) -> None:
    doc = {"@schema": SCHEMA, "markups": [
        {"type": "Line", "controlPoints": [{"label": "L", "position": [0, 0, 0]}]},
        {"type": "Fiducial", "controlPoints": [
            {"label": "a", "position": [1, 2, 3]},
            {"label": "b", "position": [0, 0, 0], "positionStatus": "undefined"},
            {"label": "c", "position": [0, 0, 0], "positionStatus": "preview"}]}]}
    path = tmp_path / "s.mrk.json"
    path.write_text(json.dumps(doc))
    assert list(read_markups(path)) == ["a"]


def _valid_doc() -> dict:
    return {"@schema": SCHEMA, "markups": [{"type": "Fiducial", "coordinateSystem": "LPS",
                                            "coordinateUnits": "mm", "controlPoints": [
                                                {"label": "a", "position": [1.0, 2.0, 3.0]},
                                                {"label": "b", "position": [4.0, 5.0, 6.0]}]}]}


def _bad(edit):
    doc = _valid_doc()
    edit(doc)
    return doc


BAD_DOCS = {
    "not an object": ([1, 2], r"expected a JSON object"),
    "no schema": (_bad(lambda d: d.pop("@schema")), r"'@schema': expected a Slicer markups"),
    "other schema": (_bad(lambda d: d.update({"@schema": "http://x/other.json"})), r"@schema"),
    "markups not a list": (_bad(lambda d: d.update(markups={})), r"'markups': expected a list"),
    "no fiducial list": (_bad(lambda d: d["markups"][0].update(type="Curve")),
                         r"at least one 'Fiducial'"),
    "markup without type": (_bad(lambda d: d["markups"][0].pop("type")), r"string 'type'"),
    "unknown system": (_bad(lambda d: d["markups"][0].update(coordinateSystem="XYZ")),
                       r"coordinateSystem: expected 'LPS' or 'RAS', got 'XYZ'"),
    "unknown units": (_bad(lambda d: d["markups"][0].update(coordinateUnits="ft")),
                      r"coordinateUnits: expected one of"),
    "points not a list": (_bad(lambda d: d["markups"][0].update(controlPoints={})),
                          r"controlPoints: expected a list"),
    "point not an object": (_bad(lambda d: d["markups"][0]["controlPoints"].append(3)),
                            r"controlPoints\[2\]: expected an object"),
    "no label": (_bad(lambda d: d["markups"][0]["controlPoints"][0].pop("label")),
                 r"label: expected a non-empty string"),
    "empty label": (_bad(lambda d: d["markups"][0]["controlPoints"][0].update(label="")),
                    r"label: expected a non-empty string"),
    "two numbers": (_bad(lambda d: d["markups"][0]["controlPoints"][0].update(position=[1, 2])),
                    r"position: expected a list of 3 finite numbers"),
    "string number": (_bad(lambda d: d["markups"][0]["controlPoints"][0].update(
        position=[1, "2", 3])), r"position: expected a list of 3 finite numbers"),
    "boolean number": (_bad(lambda d: d["markups"][0]["controlPoints"][0].update(
        position=[1, True, 3])), r"position: expected a list of 3 finite numbers"),
    "huge integer": (_bad(lambda d: d["markups"][0]["controlPoints"][0].update(
        position=[1, 10 ** 400, 3])), r"position: expected a list of 3 finite numbers"),
    "duplicate label": (_bad(lambda d: d["markups"][0]["controlPoints"][1].update(label="a")),
                        r"label: expected each landmark once, got 'a'"),
    "bad status": (_bad(lambda d: d["markups"][0]["controlPoints"][0].update(
        positionStatus="maybe")), r"positionStatus: expected"),
}


@pytest.mark.parametrize("case", sorted(BAD_DOCS))
def test_bad_structure_raises_rig_file_error(tmp_path: Path, case: str) -> None:
    doc, match = BAD_DOCS[case]
    path = tmp_path / "bad.mrk.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match=match) as info:
        read_markups(path)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text, match", [
    (b"", r"not UTF-8 JSON"), (b"{", r"not UTF-8 JSON"), (b"\xff\xfe\x00", r"not UTF-8 JSON"),
    (b"[" * 100_000, r"not UTF-8 JSON"),
    (json.dumps(_valid_doc()).replace("[1.0,", "[NaN,").encode(), r"3 finite numbers"),
    (json.dumps(_valid_doc()).replace("[1.0,", "[1e999,").encode(), r"3 finite numbers"),
], ids=["empty", "open brace", "not utf-8", "deep nesting", "NaN", "overflow"])
def test_bad_bytes_raise_rig_file_error(tmp_path: Path, text: bytes, match: str) -> None:
    path = tmp_path / "bad.mrk.json"
    path.write_bytes(text)
    with pytest.raises(RigFileError, match=match):
        read_markups(path)


def test_units_other_than_expected_are_refused(tmp_path: Path) -> None:
    path = write_markups(tmp_path / "cm.mrk.json", {"a": [1, 2, 3]}, units="cm")
    with pytest.raises(RigFileError, match=r"expected positions in mm .*got cm"):
        read_markups(path, expect_units="mm")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScanFileNotFound, match=r"markups file not found"):
        read_markups(tmp_path / "absent.mrk.json")
    with pytest.raises(FileNotFoundError):
        read_markups(tmp_path / "absent.mrk.json")


@pytest.mark.parametrize("landmarks, kwargs, match", [
    ({"a": [1, 2]}, {}, r"landmark 'a' needs a position of 3 finite numbers"),
    ({"a": [1, 2, float("nan")]}, {}, r"3 finite numbers"),
    ({"": [1, 2, 3]}, {}, r"non-empty strings"),
    ({3: [1, 2, 3]}, {}, r"non-empty strings"),
    ({"a": [1, 2, 3]}, {"units": "inch"}, r"units must be one of"),
    ({"a": [1, 2, 3]}, {"coordinate_system": "XYZ"}, r"LPS or RAS: got 'XYZ'"),
])
def test_write_refuses_bad_input(tmp_path: Path, landmarks: dict, kwargs: dict, match: str) -> None:
    path = tmp_path / "w.mrk.json"
    with pytest.raises(ExportError, match=match):
        write_markups(path, landmarks, **kwargs)
    assert not path.exists()


def test_real_scan_landmarks_round_trip_in_the_scans_frame(tmp_path: Path) -> None:
    """The workflow: a rig's landmarks go out in the scan's own frame and units, and back."""
    from scanrig.jobs import rig_scan
    scan = SHARED_SCANS / "adult_male.ply"
    skip_without_shared(scan)
    rig = rig_scan(scan)
    assert set(LANDMARK_NAMES) <= set(rig.landmarks)
    own = {n: rig.frame.to_source(lm.position) for n, lm in rig.landmarks.items()}
    path = write_markups(tmp_path / "adult_male.mrk.json", own, units=rig.frame.units)
    back = read_markups(path, expect_units=rig.frame.units)
    assert _same(own, back)
    for n, lm in rig.landmarks.items():
        np.testing.assert_allclose(rig.frame.to_internal(back[n]), lm.position, atol=1e-9)


# ---- fuzz: mutate a valid file; only a result or RigFileError may come out ----

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | finite | st.floats() | st.text(max_size=6),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                max_size=4),
    max_leaves=12)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _check_outcome(path: Path) -> None:
    try:
        got = read_markups(path)
    except RigFileError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(got, dict)
    for k, v in got.items():
        assert isinstance(k, str) and k
        assert v.shape == (3,) and v.dtype == np.float64 and np.isfinite(v).all()


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_json_level(tmp_path: Path, data) -> None:
    doc = copy.deepcopy(_valid_doc())
    for _ in range(data.draw(st.integers(1, 3))):
        where = data.draw(st.sampled_from(list(_paths(doc))))
        value = data.draw(json_values)
        if not where:
            doc = value
            continue
        parent = doc
        try:
            for key in where[:-1]:
                parent = parent[key]
            if data.draw(st.booleans()):
                parent[where[-1]] = value
            else:
                del parent[where[-1]]
        except (KeyError, IndexError, TypeError):
            continue                     # an earlier mutation removed this place
    path = tmp_path / "fuzz.mrk.json"
    path.write_text(json.dumps(doc))
    _check_outcome(path)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_byte_level(tmp_path: Path, data) -> None:
    raw = bytearray(json.dumps(_valid_doc(), indent=1).encode())
    for _ in range(data.draw(st.integers(1, 6))):
        op = data.draw(st.sampled_from(["flip", "insert", "delete", "truncate"]))
        i = data.draw(st.integers(0, max(len(raw) - 1, 0)))
        if op == "flip" and raw:
            raw[i] = data.draw(st.integers(0, 255))
        elif op == "insert":
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del raw[i:i + data.draw(st.integers(1, 8))]
        else:
            del raw[i:]
    path = tmp_path / "fuzz.mrk.json"
    path.write_bytes(bytes(raw))
    _check_outcome(path)
