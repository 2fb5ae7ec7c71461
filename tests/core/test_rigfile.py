"""rig.json and landmark files: versions, structure checks, fuzzing, atomic saves."""
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanrig.errors import RigFileError, ScanRigError
from scanrig.rigfile import load_rig, read_landmark_file, read_rig_document, save_rig


@pytest.fixture(scope="module")
def saved(tmp_path_factory, sample_rig):
    d = tmp_path_factory.mktemp("rig")
    paths = save_rig(sample_rig, d, name="sample_person")
    return paths, json.loads(paths["rig"].read_text())


def test_round_trip_is_exact(saved, sample_rig):
    paths, _ = saved
    rig = load_rig(paths["rig"])
    np.testing.assert_allclose(rig.joints, sample_rig.joints, atol=1e-9)
    for n, lm in sample_rig.landmarks.items():
        np.testing.assert_allclose(rig.landmarks[n].position, lm.position, atol=1e-9)
        assert rig.landmarks[n].source == lm.source
    for field in ("region", "bones", "weights", "u", "r", "theta"):
        np.testing.assert_array_equal(getattr(rig.skin, field), getattr(sample_rig.skin, field))
    np.testing.assert_allclose(rig.vertices, sample_rig.vertices, atol=1e-9)


def _write(tmp_path, doc, name="x.rig.json"):
    p = tmp_path / name
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


def test_newer_version_is_refused_naming_both(saved, tmp_path):
    _, doc = saved
    with pytest.raises(RigFileError, match=r"version 7.*version 1"):
        read_rig_document(_write(tmp_path, {**doc, "version": 7}))


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d.update(format="other"), "not a scanrig rig"),
    (lambda d: d["joints"]["left_calf"].update(parent="hips"), "parent"),
    (lambda d: d["joints"].pop("neck"), "missing: neck"),
    (lambda d: d["landmarks"]["left_knee"].update(position=[1, "a", 2]), "3 numbers"),
    (lambda d: d["landmarks"].update(elbow={"position": [0, 0, 0]}), "unknown landmark"),
    (lambda d: d.update(units="km"), "units"),
    (lambda d: d["landmarks"]["left_knee"].update(confidence=3), "confidence"),
    (lambda d: d.update(skin="../../etc/passwd"), "skin"),
])
def test_bad_structure_refused_in_one_line(saved, tmp_path, mutate, match):
    _, doc = saved
    d = json.loads(json.dumps(doc))
    mutate(d)
    with pytest.raises(RigFileError, match=match) as e:
        read_rig_document(_write(tmp_path, d))
    assert "\n" not in str(e.value)


def test_nan_in_json_is_refused(saved, tmp_path):
    _, doc = saved
    text = json.dumps(doc).replace(str(doc["joints"]["neck"]["position"][0]), "NaN", 1)
    with pytest.raises(RigFileError, match="non-finite"):
        read_rig_document(_write(tmp_path, text))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_rig_and_landmark_readers_raise_only_project_errors(saved, tmp_path, data):
    paths, doc = saved
    raw = paths["rig"].read_bytes()
    kind = data.draw(st.sampled_from(["bytes", "json"]))
    if kind == "bytes":
        b = bytearray(raw)
        for _ in range(data.draw(st.integers(1, 8))):
            i = data.draw(st.integers(0, len(b) - 1))
            b[i] = data.draw(st.integers(0, 255))
        if data.draw(st.booleans()):
            b = b[: data.draw(st.integers(0, len(b)))]
        blob = bytes(b)
    else:
        d = json.loads(raw)
        junk = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True),
                         st.text(max_size=5), st.lists(st.integers(), max_size=4))
        key = data.draw(st.sampled_from(sorted(d)))
        d[key] = data.draw(junk)
        blob = json.dumps(d).encode()
    p = tmp_path / "fuzz.rig.json"
    p.write_bytes(blob)
    for reader in (read_rig_document, read_landmark_file):
        try:
            reader(p)
        except ScanRigError:
            pass


def test_landmark_file_forms(tmp_path):
    p = _write(tmp_path, {"landmarks": {"left_elbow": {"position": [1, 2, 3]},
                                        "right_knee": [4, 5, 6]}}, "lm.json")
    got = read_landmark_file(p)
    np.testing.assert_array_equal(got["left_elbow"], [1, 2, 3])
    np.testing.assert_array_equal(got["right_knee"], [4, 5, 6])
    with pytest.raises(RigFileError, match="expected"):
        read_landmark_file(_write(tmp_path, [1, 2], "bad.json"))


KILL_SCRIPT = r"""
import sys, numpy as np
from scanrig.atomic import atomic_write_bytes
path, seed = sys.argv[1], int(sys.argv[2])
rng = np.random.default_rng(seed)
print("ready", flush=True)
while True:
    n = int(rng.integers(1, 8)) * 1_000_000
    atomic_write_bytes(path, bytes([n // 1_000_000]) * n)
"""


def test_killing_a_saving_process_never_leaves_a_broken_file(tmp_path):
    """The target is always a complete file: all bytes equal to the first, of that length."""
    target = tmp_path / "out.bin"
    target.write_bytes(bytes([1]) * 1_000_000)
    rng = np.random.default_rng(0)
    for trial in range(12):
        proc = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT, str(target), str(trial)],
                                stdout=subprocess.PIPE)
        proc.stdout.readline()
        time.sleep(float(rng.uniform(0.01, 0.4)))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        data = target.read_bytes()
        assert len(data) % 1_000_000 == 0 and len(data) == data[0] * 1_000_000
        assert data.count(data[0]) == len(data)
    # leftovers of killed writes are only hidden temporary files, never the target
    assert all(p.name.startswith(".out.bin.") for p in tmp_path.iterdir() if p != target)
