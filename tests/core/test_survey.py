"""Surveys: many scans rigged on a Dask LocalCluster (2 worker processes) through
``scanrig rig --scheduler``, resumed, and surviving a killed worker or a killed client;
and the pure parts of scanrig.survey (inputs, header sizes, summary, crash counting)."""
import json
import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import SAMPLE, SHARED_SCANS, needs_shared

from scanrig.errors import ScanError, ScanRigError
from scanrig.io.mesh import write_obj, write_off, write_ply, write_stl
from scanrig.survey import (
    BYTES_PER_TRIANGLE,
    RigOptions,
    ScanResult,
    SurveySummary,
    expand_inputs,
    memory_needed,
    parse_size,
    read_summary,
    scan_triangle_count,
    survey_task,
)

#: the first ten scans of ../shared/README.md's first table, the bundled sample and one small
#: scan of the second table: twelve that rig today
TWELVE = ["adult_male", "adult_female", "child", "older_heavy_female", "tall_muscular_tpose",
          "thin_female_metres_yup", "male_floor_outliers_yaw30", "female_arms_close",
          "adult_male_dense", "male_hair_hole_seams", "male_coarse_25k_floor"]


def twelve_scans() -> list[Path]:
    return [SHARED_SCANS / f"{n}.ply" for n in TWELVE] + [SAMPLE]


def rig_cmd(*args) -> list[str]:
    return [sys.executable, "-m", "scanrig", "rig", *map(str, args)]


def run(*args, timeout=900):
    return subprocess.run(rig_cmd(*args), capture_output=True, text=True, timeout=timeout)


def rows(out: Path) -> dict[str, dict]:
    return {Path(r["scan"]).stem: r for r in read_summary(out / "summary.csv")}


def joints(path: Path) -> dict[str, np.ndarray]:
    doc = json.loads(path.read_text())
    return {n: np.array(j["position"]) for n, j in doc["joints"].items()}


def assert_no_partial_file(out: Path) -> None:
    """Every file in ``out`` is whole: no temporaries, JSON parses, npz loads, glb lengths."""
    assert not list(out.rglob("*.tmp")), list(out.rglob("*.tmp"))
    for p in out.glob("*.json"):
        json.loads(p.read_text())
    for p in out.glob("*.skin.npz"):
        with np.load(p) as z:
            assert z["weights"].shape[1] == 4
    for p in out.glob("*.glb"):
        data = p.read_bytes()
        magic, _, length = struct.unpack("<4sII", data[:12])
        assert magic == b"glTF" and length == len(data), p
    for p in out.glob("*.bvh"):
        text = p.read_text()
        assert text.startswith("HIERARCHY") and "MOTION" in text and text.endswith("\n"), p


# ---------------------------------------------------------------------------- pure parts


def test_expand_inputs_folders_lists_and_paths(tmp_path):
    scans = tmp_path / "scans"
    scans.mkdir()
    for n in ("b.ply", "a.obj", "c.stl", "notes.txt", "a.rig.json"):
        (scans / n).write_text("x")
    listing = tmp_path / "list.txt"
    listing.write_text(f"# a survey\n\nscans/b.ply\n{tmp_path / 'other.ply'}\n  scans/a.obj  \n")
    got = expand_inputs([scans, listing, tmp_path / "missing.ply"])
    assert got == [str(scans / "a.obj"), str(scans / "b.ply"), str(scans / "c.stl"),
                   str(tmp_path / "other.ply"), str(tmp_path / "missing.ply")]
    (tmp_path / "empty").mkdir()
    with pytest.raises(ScanError, match="holds no scan files"):
        expand_inputs([tmp_path / "empty"])
    (tmp_path / "blank.txt").write_text("# nothing\n\n")
    with pytest.raises(ScanError, match="names no scans"):
        expand_inputs([tmp_path / "blank.txt"])


def test_triangle_count_from_each_header(tmp_path):
    t = np.linspace(0, 1, 7)
    V = np.stack([t, t ** 2, t ** 3], 1)
    F = np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6], [0, 2, 4], [1, 3, 5]])
    for write, name in ((write_ply, "m.ply"), (write_obj, "m.obj"), (write_off, "m.off"),
                        (write_stl, "m.stl")):
        write(tmp_path / name, V, F)
        assert scan_triangle_count(tmp_path / name) == 5, name
    write_ply(tmp_path / "a.ply", V, F, binary=False)
    write_stl(tmp_path / "a.stl", V, F, binary=False)
    (tmp_path / "m.vtk").write_text(
        "# vtk DataFile Version 3.0\nm\nASCII\nDATASET POLYDATA\nPOINTS 7 float\n"
        + " ".join(map(str, V.ravel())) + "\nPOLYGONS 5 20\n"
        + "\n".join("3 " + " ".join(map(str, f)) for f in F) + "\n")
    (tmp_path / "m.vtp").write_text(
        '<?xml version="1.0"?>\n<VTKFile type="PolyData"><PolyData>'
        '<Piece NumberOfPoints="7" NumberOfPolys="3"></Piece>'
        '<Piece NumberOfPoints="7" NumberOfPolys="2"></Piece></PolyData></VTKFile>\n')
    (tmp_path / "c.off").write_text("COFF\n# colours\n7 5 0\n")
    for name in ("a.ply", "a.stl", "m.vtk", "m.vtp", "c.off"):
        assert scan_triangle_count(tmp_path / name) == 5, name
    assert scan_triangle_count(tmp_path / "nope.ply") is None
    (tmp_path / "junk.ply").write_bytes(b"ply\nformat ascii 1.0\nend_header\n")
    assert scan_triangle_count(tmp_path / "junk.ply") is None


@needs_shared
def test_dense_scan_header_and_its_memory_need():
    assert scan_triangle_count(SHARED_SCANS / "adult_male_dense.ply") == 394276
    # measured 297 MB above the baseline for this scan; the estimate must cover it
    assert 297e6 < memory_needed(394276) < 400e6
    assert BYTES_PER_TRIANGLE * 2_000_000 > 1.5e9


def test_parse_size():
    assert parse_size("4GB") == 4_000_000_000
    assert parse_size("1.5g") == 1_500_000_000
    assert parse_size("500MiB") == 500 * 2 ** 20
    assert parse_size("800000") == 800000
    with pytest.raises(ScanRigError, match="memory size"):
        parse_size("lots")


def test_oversized_scan_refused_before_reading(tmp_path):
    # a header claiming 10M faces and no body at all: refused from the header alone
    fake = tmp_path / "huge.ply"
    fake.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 5000000\n"
                     b"property float x\nproperty float y\nproperty float z\n"
                     b"element face 10000000\nproperty list uchar int vertex_indices\n"
                     b"end_header\n")
    r = run(fake, "-o", tmp_path / "out", "--max-memory", "2GB")
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        "huge.ply: 10,000,000 triangles need about 8.0 GB to rig, over the 2.0 GB allowed per "
        "scan (--max-memory, or the worker's memory limit); simplify the scan or raise the limit"]
    assert not (tmp_path / "out").exists()


def test_a_scans_task_is_its_own_per_output_folder(tmp_path):
    # Dask runs a key once: two surveys of one scan into two folders on one scheduler must
    # not share the task, or the second folder gets no files
    from scanrig import survey
    scan = tmp_path / "a.ply"
    scan.write_bytes(b"ply")
    key = survey._task_key(str(scan), "f" * 16, False, str(tmp_path / "one"))
    assert key == survey._task_key(str(scan), "f" * 16, False, str(tmp_path / "one"))
    assert key != survey._task_key(str(scan), "f" * 16, False, str(tmp_path / "two"))
    assert key != survey._task_key(str(scan), "e" * 16, False, str(tmp_path / "one"))
    assert key.startswith("scanrig-rig-a-")


def test_summary_rows_replace_and_keep_earlier_ones(tmp_path):
    path = tmp_path / "summary.csv"
    s = SurveySummary(path, ["/a.ply", "/b.ply"], min_interval=0.0)
    s.record(ScanResult("/b.ply", "refused", "b.ply: empty, with a, comma", sha256="bb"))
    assert [r["scan"] for r in read_summary(path)] == ["/b.ply"]
    s.record(ScanResult("/a.ply", "rigged", "/o/a.rig.json", sha256="aa", seconds=1.234,
                        warnings=("limb_asymmetry: left arm 12% longer",)))
    got = read_summary(path)
    assert [r["scan"] for r in got] == ["/a.ply", "/b.ply"]
    assert got[0]["warnings"] == "1" and got[0]["seconds"] == "1.23"
    assert got[1]["message"] == "b.ply: empty, with a, comma"
    # a later run over /b.ply only keeps /a.ply's row after its own
    s2 = SurveySummary(path, ["/b.ply"], min_interval=0.0)
    s2.record(ScanResult("/b.ply", "rigged", "/o/b.rig.json", sha256="bb"))
    assert [(r["scan"], r["status"]) for r in read_summary(path)] == [
        ("/b.ply", "rigged"), ("/a.ply", "rigged")]
    with pytest.raises(ValueError, match="status"):
        ScanResult("/c.ply", "skipped", "")


def test_a_scan_that_crashed_its_worker_twice_is_an_error(tmp_path):
    scan = tmp_path / "sample_person.ply"
    scan.write_bytes(SAMPLE.read_bytes())
    out = tmp_path / "out"
    state = out / ".survey"
    state.mkdir(parents=True)
    # two attempts started and never returned (their worker was killed)
    (state / "sample_person.attempt").write_text("2 4242\n")
    opts = RigOptions(out_dir=str(out))
    res = survey_task(str(scan), opts, opts.fingerprint())
    assert res.status == "error" and "crashed its worker 2 times" in res.message
    assert not (out / "sample_person.rig.json").exists()
    assert not (state / "sample_person.attempt").exists()


def test_a_retry_after_a_crash_removes_the_dead_attempts_temporaries(tmp_path):
    scan = tmp_path / "sample_person.ply"
    scan.write_bytes(SAMPLE.read_bytes())
    out = tmp_path / "out"
    (out / ".survey").mkdir(parents=True)
    (out / ".survey" / "sample_person.attempt").write_text("1 4242\n")
    stale = out / ".sample_person.glb.abc123.tmp"          # killed inside atomic_open
    stale.write_bytes(b"glTF half")
    other = out / ".other.glb.abc123.tmp"                    # another scan's: left alone
    other.write_bytes(b"x")
    opts = RigOptions(out_dir=str(out))
    res = survey_task(str(scan), opts, opts.fingerprint())
    assert res.status == "rigged", res.message
    assert not stale.exists() and other.exists()
    assert (out / ".survey" / "sample_person.done").exists()
    assert not (out / ".survey" / "sample_person.attempt").exists()
    # and now it is up to date
    again = survey_task(str(scan), opts, opts.fingerprint())
    assert again.skipped and again.status == "rigged"
    forced = survey_task(str(scan), opts, opts.fingerprint(), force=True)
    assert not forced.skipped


# ---------------------------------------------------------------------------- on a cluster


def _local_cluster():
    distributed = pytest.importorskip("distributed")   # the optional extra scanrig[cluster]
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


@pytest.fixture(scope="module")
def scheduler():
    """One cluster for the tests that kill no worker."""
    yield from _local_cluster()


@pytest.fixture
def fresh_scheduler():
    """A cluster of its own for a test that kills workers: a shared one would carry the
    restarted workers (and the scheduler's memory of the killed ones) into the next test."""
    yield from _local_cluster()


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The twelve scans rigged without Dask (the reference)."""
    out = tmp_path_factory.mktemp("serial")
    r = run(*twelve_scans(), "-o", out)
    assert r.returncode == 0, r.stderr
    return out


@needs_shared
def test_survey_gives_the_serial_joints_and_a_rerun_skips_all(scheduler, serial, tmp_path):
    out = tmp_path / "survey"
    r = run(*twelve_scans(), "-o", out, "--scheduler", scheduler)
    assert r.returncode == 0, r.stderr
    got = rows(out)
    assert len(got) == 12 and {r["status"] for r in got.values()} == {"rigged"}
    assert [Path(r["scan"]).stem for r in read_summary(out / "summary.csv")] == \
        [p.stem for p in twelve_scans()]
    for p in twelve_scans():
        a, b = joints(serial / f"{p.stem}.rig.json"), joints(out / f"{p.stem}.rig.json")
        for name in a:
            np.testing.assert_allclose(b[name], a[name], atol=1e-6, err_msg=f"{p.stem} {name}")
        assert len(got[p.stem]["sha256"]) == 64
    # per-scan lines in input order
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("rigged ")]
    assert [Path(ln.split()[1]).name for ln in lines] == \
        [f"{p.stem}.rig.json" for p in twelve_scans()]
    before = {p: p.stat().st_mtime_ns for p in out.glob("*.rig.json")}
    r2 = run(*twelve_scans(), "-o", out, "--scheduler", scheduler)
    assert r2.returncode == 0, r2.stderr
    again = rows(out)
    assert len(again) == 12
    assert all(r["message"].startswith("skipped: up to date") for r in again.values())
    assert all(again[k]["sha256"] == got[k]["sha256"] for k in got)
    assert "12 of 12 scans rigged (12 up to date, not rigged again)" in r2.stdout
    assert {p: p.stat().st_mtime_ns for p in out.glob("*.rig.json")} == before
    # --force rigs one again
    r3 = run(SAMPLE, "-o", out, "--scheduler", scheduler, "--force")
    assert r3.returncode == 0 and "rigged " in r3.stdout
    assert not rows(out)["sample_person"]["message"].startswith("skipped")


def _wait_for(predicate, proc, timeout=300.0, what=""):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        got = predicate()
        if got:
            return got
        if proc.poll() is not None:
            pytest.fail(f"the survey ended (exit {proc.returncode}) before {what}")
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


def _attempt_marks(out: Path) -> list[tuple[str, int, int]]:
    marks = []
    for p in (out / ".survey").glob("*.attempt"):
        try:
            count, pid = map(int, p.read_text().split())
        except (OSError, ValueError):
            continue
        marks.append((p.name[: -len(".attempt")], count, pid))
    return marks


@needs_shared
def test_a_worker_killed_mid_scan_is_retried_and_nothing_is_partial(fresh_scheduler, tmp_path):
    scheduler = fresh_scheduler
    out = tmp_path / "survey"
    proc = subprocess.Popen(rig_cmd(*twelve_scans(), "-o", out, "--scheduler", scheduler),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # wait for the third scan to start on a worker, then SIGKILL that worker while it rigs
    marks = _wait_for(lambda: [m for m in _attempt_marks(out) if m[0] == TWELVE[2]], proc,
                      what="the third scan started")
    name, count, pid = marks[0]
    assert count == 1
    os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=900)
    assert proc.returncode == 0, stderr
    got = rows(out)
    assert len(got) == 12 and all(r["status"] == "rigged" for r in got.values()), got
    assert not got[name]["message"].startswith("skipped")
    assert "12 of 12 scans rigged" in stdout
    assert not list((out / ".survey").glob("*.attempt"))
    assert_no_partial_file(out)
    assert len(list(out.glob("*.rig.json"))) == 12


@needs_shared
def test_a_scan_that_kills_its_worker_twice_is_an_error_and_the_rest_go_on(fresh_scheduler,
                                                                            tmp_path):
    scheduler = fresh_scheduler
    scans = [SAMPLE, SHARED_SCANS / "male_coarse_25k_floor.ply", SHARED_SCANS / "adult_male.ply"]
    out = tmp_path / "survey"
    proc = subprocess.Popen(rig_cmd(*scans, "-o", out, "--scheduler", scheduler),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for attempt in (1, 2):
        marks = _wait_for(lambda: [m for m in _attempt_marks(out)
                                   if m[0] == "adult_male" and m[1] == attempt], proc,
                          what=f"attempt {attempt} at adult_male")
        os.kill(marks[0][2], signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=600)
    got = rows(out)
    assert proc.returncode == 1, f"{stdout}\n{got}\n{stderr[-4000:]}"
    assert got["adult_male"]["status"] == "error"
    assert "crashed its worker 2 times" in got["adult_male"]["message"]
    assert got["sample_person"]["status"] == got["male_coarse_25k_floor"]["status"] == "rigged"
    # a result held by a killed worker is lost with it, and Dask runs its task again: that
    # scan is then found up to date, not rigged twice (the count says so)
    assert re.search(r"^2 of 3 scans rigged( \(1 up to date, not rigged again\))?; "
                     r"failed: adult_male\.ply$", stdout, flags=re.M), stdout
    assert not (out / "adult_male.rig.json").exists()
    assert_no_partial_file(out)


@needs_shared
def test_a_killed_client_rerun_finishes_the_set_rigging_none_twice(scheduler, tmp_path):
    scans = twelve_scans()[:4] + twelve_scans()[-2:]          # six, to keep the test short
    out = tmp_path / "survey"
    proc = subprocess.Popen(rig_cmd(*scans, "-o", out, "--scheduler", scheduler),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: len(rows(out)) >= 2, proc, what="two rows in summary.csv")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    first = rows(out)                       # a valid file, with the rows done so far
    assert 2 <= len(first) < 6 and all(r["status"] == "rigged" for r in first.values())
    stamps = {k: os.stat(out / f"{k}.rig.json").st_mtime_ns for k in first}
    r = run(*scans, "-o", out, "--scheduler", scheduler)
    assert r.returncode == 0, r.stderr
    second = rows(out)
    assert len(second) == 6 and all(r["status"] == "rigged" for r in second.values())
    for k in first:                          # rigged by the first run: not rigged again
        assert second[k]["message"].startswith("skipped: up to date"), second[k]
        assert os.stat(out / f"{k}.rig.json").st_mtime_ns == stamps[k]
    assert_no_partial_file(out)


@needs_shared
def test_ctrl_c_leaves_a_valid_summary_and_exit_130(scheduler, tmp_path):
    # more scans than the workers can finish between the first row and the signal, even on
    # a loaded machine (with four, all could be done before SIGINT landed: exit 0; with
    # eight, once at a load average of 2.5): every shared scan, some 30 s of work
    scans = sorted(SHARED_SCANS.glob("*.ply"))
    assert len(scans) >= 20
    out = tmp_path / "survey"
    # a test run in the background of a shell without job control (`cmd &` in a script, a CI
    # runner's) ignores SIGINT, and a child inherits an ignored signal through exec, so its
    # Python would never raise KeyboardInterrupt and the survey would run to its end (exit
    # 0): the child starts with Ctrl-C's default, as it has under a terminal (a handled
    # signal is reset to the default by exec)
    ignored = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(rig_cmd(*scans, "-o", out, "--scheduler", scheduler),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, ignored)
    _wait_for(lambda: len(rows(out)) >= 1, proc, what="a row in summary.csv")
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines() == ["scanrig: interrupted"]
    got = rows(out)
    assert 1 <= len(got) < len(scans) and all(r["status"] == "rigged" for r in got.values())
    printed = {Path(ln.split()[1]).name[: -len(".rig.json")] for ln in stdout.splitlines()
               if ln.startswith("rigged ")}
    assert printed <= set(got)               # lines wait for the scans before them


def test_a_bad_scan_is_one_refused_row_and_exit_2(scheduler, tmp_path):
    scan = tmp_path / "sample_person.ply"
    scan.write_bytes(SAMPLE.read_bytes())
    (tmp_path / "empty.ply").write_bytes(b"")
    listing = tmp_path / "scans.txt"
    listing.write_text("sample_person.ply\nempty.ply\n")
    out = tmp_path / "out"
    r = run(listing, "-o", out, "--scheduler", scheduler)
    assert r.returncode == 2, r.stderr
    got = rows(out)
    assert got["sample_person"]["status"] == "rigged"
    assert got["empty"]["status"] == "refused" and "empty" in got["empty"]["message"]
    assert r.stderr.strip().splitlines() == [got["empty"]["message"]]
    assert "1 of 2 scans rigged; failed: empty.ply" in r.stdout
    assert not (out / "empty.rig.json").exists()


@needs_shared
def test_a_scan_over_the_workers_memory_budget_is_refused_up_front(tmp_path):
    distributed = pytest.importorskip("distributed")
    # 400 MB a worker: 0.8 x 400 - 150 = 170 MB a task; the dense scan needs about 340 MB
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  memory_limit="400MB", dashboard_address=":0") as cluster:
        out = tmp_path / "out"
        r = run(SAMPLE, SHARED_SCANS / "adult_male_dense.ply", "-o", out,
                "--scheduler", cluster.scheduler_address)
    assert r.returncode == 2, r.stderr
    got = rows(out)
    assert got["sample_person"]["status"] == "rigged"
    dense = got["adult_male_dense"]
    assert dense["status"] == "refused" and float(dense["seconds"]) < 5
    assert dense["message"] == (
        "adult_male_dense.ply: 394,276 triangles need about 340 MB to rig, over the 170 MB "
        "allowed per scan (--max-memory, or the worker's memory limit); simplify the scan or "
        "raise the limit")
    assert not (out / "adult_male_dense.rig.json").exists()


def test_unreachable_scheduler_is_one_line(tmp_path):
    pytest.importorskip("distributed")
    r = subprocess.run(rig_cmd(SAMPLE, "-o", tmp_path, "--scheduler", "tcp://127.0.0.1:9"),
                       capture_output=True, text=True, timeout=120,
                       env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"})
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in r.stderr
    for bad in ("tcp://", "localhost:port", "nosuch://host:1"):
        r = subprocess.run(rig_cmd(SAMPLE, "-o", tmp_path, "--scheduler", bad),
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2
        assert "expected a Dask scheduler address such as tcp://HOST:8786" in _one_line(r), bad


def _one_line(r) -> str:
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_a_rigged_line_names_the_arms_proposed_unseen():
    from types import SimpleNamespace

    from scanrig.rigging.qa import QAWarning
    from scanrig.survey import _notes
    arm = tuple(f"right_{a}" for a in ("armpit", "acromion", "elbow", "wrist", "fingertip"))
    rig = SimpleNamespace(dropped={"floor": 12}, warnings=(
        QAWarning("low_confidence", "waist is likely misplaced", ("waist",)),
        QAWarning("arm_proposed", "right_armpit is proposed, not seen", arm)))
    assert _notes(rig) == ["dropped 12 floor-plate vertices", "right arm proposed, not seen",
                           "2 QA warnings: check waist, " + ", ".join(arm)]
    rig.warnings = rig.warnings[:1]
    assert _notes(rig)[1:] == ["1 QA warning: check waist"]


def test_ctrl_c_while_a_survey_waits_on_dask_is_taken_before_dask_sees_it():
    # a KeyboardInterrupt inside Dask's sync() before its coroutine starts made Dask's own
    # cancel raise NameError in the loop's thread, logged with a traceback after the survey's
    # one line (once in a CI run of test_ctrl_c_leaves_a_valid_summary_and_exit_130)
    from scanrig import survey
    before = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        previous = survey._interruptible()
        assert previous is signal.default_int_handler
        with pytest.raises(survey._Interrupted):
            try:                       # as the survey's loop takes a task's errors
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)
            except Exception:
                pytest.fail("Ctrl-C was taken for a task's error")
        signal.signal(signal.SIGINT, previous)
        signal.signal(signal.SIGINT, signal.SIG_IGN)      # a survey run with Ctrl-C ignored
        assert survey._interruptible() is None
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)
