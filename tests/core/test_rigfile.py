"""rig.json and landmark files: versions, structure checks, fuzzing, atomic saves."""
import json
import signal
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from scanrig.errors import RigFileError, ScanRigError
from scanrig.io.rigfile import load_rig, read_landmark_file, read_rig_document, save_rig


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


#: a child that saves with scanrig.io.atomic and SIGKILLs itself at one named point of the save:
#: "created" (temporary file made), "written:N" (N bytes of the data written and flushed),
#: "synced" (fsync done, not yet renamed), "replaced" (renamed into place)
KILL_SCRIPT = r"""
import os, signal, sys, tempfile
import scanrig.io.atomic
path, point, size = sys.argv[1], sys.argv[2], int(sys.argv[3])
kind, _, arg = point.partition(":")

def die():
    print("killed at", point, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)

def then_die(real):
    def call(*args, **kwargs):
        out = real(*args, **kwargs)
        die()
        return out
    return call

class WritesThenDies:
    def __init__(self, fh, n):
        self.fh, self.n = fh, n
    def __enter__(self):
        return self
    def __exit__(self, *exc):
        return self.fh.__exit__(*exc)
    def write(self, data):
        self.fh.write(data[:self.n])
        self.fh.flush()
        die()
    def __getattr__(self, name):
        return getattr(self.fh, name)

if kind == "created":
    tempfile.mkstemp = then_die(tempfile.mkstemp)
elif kind == "written":
    real_fdopen = os.fdopen
    os.fdopen = lambda *a, **k: WritesThenDies(real_fdopen(*a, **k), int(arg))
elif kind == "synced":
    os.fsync = then_die(os.fsync)
elif kind == "replaced":
    os.replace = then_die(os.replace)
scanrig.io.atomic.atomic_write_bytes(path, bytes([7]) * size)
print("not killed", flush=True)
"""


def test_killing_a_saving_process_never_leaves_a_broken_file(tmp_path):
    """Killed at each point of a save, the target is the old file, complete, until the rename
    and the new file, complete, after it; only hidden temporary files are left over."""
    target = tmp_path / "out.bin"
    old = bytes([1]) * 1_000_000
    size = 3_000_000
    before_rename = ["created", "written:0", "written:1", f"written:{size // 2}",
                     f"written:{size - 1}", f"written:{size}", "synced"]
    for point in before_rename + ["replaced"]:
        target.write_bytes(old)
        run = subprocess.run([sys.executable, "-c", KILL_SCRIPT, str(target), point, str(size)],
                             capture_output=True, text=True, timeout=120)
        # the save reached the point and was killed there
        assert run.returncode == -signal.SIGKILL, (point, run.returncode, run.stderr[-2000:])
        assert run.stdout.strip() == f"killed at {point}", (point, run.stdout)
        data = target.read_bytes()
        if point == "replaced":
            assert data == bytes([7]) * size
        else:
            assert data == old, point
    # the killed writes left their hidden temporary files (one per kill before the rename)
    # and never a partial target
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p != target)
    assert len(leftovers) == len(before_rename)
    assert all(n.startswith(".out.bin.") and n.endswith(".tmp") for n in leftovers)
    sizes = sorted(p.stat().st_size for p in tmp_path.iterdir() if p != target)
    assert sizes == [0, 0, 1, size // 2, size - 1, size, size]


def test_save_rig_runs_meanwhile_beside_the_skin_and_still_writes_the_rig(tmp_path, sample_rig):
    seen = []

    def meanwhile():
        seen.append(sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")))
        raise ValueError("the other files failed")

    with pytest.raises(ValueError, match="the other files failed"):
        save_rig(sample_rig, tmp_path, name="s", meanwhile=meanwhile)
    # called once, before the rig.json exists; the rig.json and its skin are written after it
    assert len(seen) == 1 and "s.rig.json" not in seen[0]
    rig = load_rig(tmp_path / "s.rig.json")
    np.testing.assert_array_equal(rig.skin.weights, sample_rig.skin.weights)


def test_save_rig_with_meanwhile_raises_a_failed_skin_and_writes_no_rig(tmp_path, sample_rig):
    (tmp_path / "s.skin.npz").mkdir()                  # the skin cannot replace a folder
    called = []
    with pytest.raises(OSError):
        save_rig(sample_rig, tmp_path, name="s", meanwhile=lambda: called.append(1))
    assert called == [1]
    assert not (tmp_path / "s.rig.json").exists()
