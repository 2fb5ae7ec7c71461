"""The scanrig command as a user runs it: exit codes, one-line errors, nothing half-written."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from corpus import BAD_INPUTS, GOOD_INPUTS, make_corpus
from helpers import needs_shared, shared_scan_paths


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "scanrig", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    return make_corpus(tmp_path_factory.mktemp("corpus"))


@pytest.mark.parametrize("name", sorted(BAD_INPUTS))
def test_bad_input_exit_2_one_line_no_output(corpus, tmp_path, name):
    out = tmp_path / "out"
    r = run("rig", corpus[name], "-o", out)
    assert r.returncode == 2, r.stderr
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    import re
    assert re.search(BAD_INPUTS[name], lines[0]), lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_missing_file(tmp_path):
    r = run("rig", tmp_path / "nope.ply", "-o", tmp_path / "out")
    assert r.returncode == 2 and "not found" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", GOOD_INPUTS)
def test_inputs_that_must_still_rig(corpus, tmp_path, name):
    r = run("rig", corpus[name], "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / f"{Path(name).stem}.rig.json").read_text())
    assert sum(doc["regions"].values()) > 1000


def test_rig_writes_every_file_in_the_scans_frame(sample_copy, tmp_path):
    r = run("rig", sample_copy, "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "sample_person.rig.json").read_text())
    assert doc["format"] == "scanrig.rig" and doc["version"] == 1
    assert doc["units"] == "mm" and doc["source"]["up"] == "z"
    assert len(doc["source"]["sha256"]) == 64
    assert len(doc["joints"]) == 19 and doc["joints"]["hips"]["parent"] is None
    # positions are in the scan's own millimetres: the head is about 1.5-1.7 m up in z
    assert 1400 < doc["joints"]["head"]["position"][2] < 1800
    assert {p["kind"] for p in doc["planes"]} >= {"bisector", "shoulder", "three_fifths"}
    skin = np.load(tmp_path / doc["skin"])
    n = len(skin["region"])
    assert skin["weights"].shape == (n, 4) and skin["bones"].shape == (n, 4)
    for f in ("sample_person.glb", "sample_person.mrk.json"):
        assert (tmp_path / f).stat().st_size > 0
    # no temporary files left behind
    assert not list(tmp_path.glob(".*.tmp"))


def test_default_output_is_beside_the_scan_and_never_overwrites_it(sample_copy):
    before = sample_copy.read_bytes()
    r = run("rig", sample_copy)
    assert r.returncode == 0, r.stderr
    assert (sample_copy.parent / "sample_person.rig.json").exists()
    assert sample_copy.read_bytes() == before


def test_many_scans_one_bad_others_rigged(corpus, sample_copy, tmp_path):
    r = run("rig", sample_copy, corpus["empty.ply"], "-j", "2", "-o", tmp_path)
    assert r.returncode == 2
    assert (tmp_path / "sample_person.rig.json").exists()
    assert not (tmp_path / "empty.rig.json").exists()
    assert "1 of 2 scans rigged" in r.stdout


def test_landmarks_file_is_used_as_given(sample_copy, tmp_path):
    r = run("rig", sample_copy, "-o", tmp_path / "a")
    doc = json.loads((tmp_path / "a" / "sample_person.rig.json").read_text())
    elbow = np.array(doc["landmarks"]["left_elbow"]["position"])
    moved = (elbow + [0, 0, 60.0]).tolist()            # 6 cm up the arm (Z up, mm)
    lm = tmp_path / "lm.json"
    lm.write_text(json.dumps({"landmarks": {"left_elbow": {"position": moved}}}))
    r = run("rig", sample_copy, "-o", tmp_path / "b", "--landmarks", lm)
    assert r.returncode == 0, r.stderr
    doc2 = json.loads((tmp_path / "b" / "sample_person.rig.json").read_text())
    assert doc2["landmarks"]["left_elbow"]["source"] == "manual"
    assert doc2["landmarks"]["right_elbow"]["source"] == "auto"
    j1 = np.array(doc["joints"]["left_lowerarm"]["position"])
    j2 = np.array(doc2["joints"]["left_lowerarm"]["position"])
    assert j2[2] - j1[2] > 30                           # the elbow joint followed it up
    assert doc2["joints"]["right_lowerarm"] == doc["joints"]["right_lowerarm"]
    # a rig.json works as a landmark file too, and reproduces that rig
    r = run("rig", sample_copy, "-o", tmp_path / "c", "--landmarks",
            tmp_path / "b" / "sample_person.rig.json")
    doc3 = json.loads((tmp_path / "c" / "sample_person.rig.json").read_text())
    for n in doc2["joints"]:
        np.testing.assert_allclose(doc3["joints"][n]["position"], doc2["joints"][n]["position"],
                                   atol=0.5)


def test_bad_landmarks_file(sample_copy, tmp_path):
    lm = tmp_path / "lm.json"
    lm.write_text('{"landmarks": {"left_elbo": {"position": [0, 0, 0]}}}')
    r = run("rig", sample_copy, "-o", tmp_path / "o", "--landmarks", lm)
    assert r.returncode == 2 and "left_elbo" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@needs_shared
def test_every_reference_scan_rigs_with_exit_0(tmp_path):
    scans = shared_scan_paths()
    r = run("rig", *scans, "-j", "2", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    assert len(list(tmp_path.glob("*.rig.json"))) == len(scans)


def _one_line(r) -> str:
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_output_that_is_a_file_is_one_line_exit_2(sample_copy, tmp_path, jobs):
    (tmp_path / "afile").write_text("x")
    other = tmp_path / "other.ply"
    other.write_bytes(sample_copy.read_bytes())
    for out, why in ((tmp_path / "afile", "is a file"),
                     (tmp_path / "afile" / "sub", "cannot create the output folder")):
        r = run("rig", sample_copy, other, "-j", jobs, "-o", out)
        assert r.returncode == 2, r.stderr
        assert why in _one_line(r)
        assert r.stdout == ""
    assert (tmp_path / "afile").read_text() == "x"


def test_output_folder_that_cannot_be_created_is_one_line_exit_2(sample_copy):
    r = run("rig", sample_copy, "-o", "/proc/scanrig-cannot-be-here/out")
    assert r.returncode == 2
    assert "cannot create the output folder" in _one_line(r)


def test_zero_jobs_refused(sample_copy, tmp_path):
    r = run("rig", sample_copy, "-j", "0", "-o", tmp_path / "o")
    assert r.returncode == 2
    assert "-j/--jobs must be 1 or more, got 0" in _one_line(r)
    assert not (tmp_path / "o").exists()


@needs_shared
def test_batch_lines_in_input_order(sample_copy, tmp_path):
    # the sample takes about three times as long as the 26K-triangle scan: with two processes
    # the second finishes first, and its line must still come second
    small = Path(shared_scan_paths()[0]).parent / "male_coarse_25k_floor.ply"
    r = run("rig", sample_copy, small, "-j", "2", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [l for l in r.stdout.splitlines() if l.startswith("rigged ")]
    assert [Path(l.split()[1]).name for l in lines] == ["sample_person.rig.json",
                                                         "male_coarse_25k_floor.rig.json"]


def test_folder_and_list_inputs(sample_copy, tmp_path):
    listing = tmp_path / "scans.txt"
    listing.write_text(f"# one scan\n{sample_copy.name}\n")
    r = run("rig", listing, sample_copy.parent, "-o", tmp_path / "o")   # the same scan twice
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("rigged ") == 1
    assert (tmp_path / "o" / "sample_person.rig.json").exists()


def test_two_scans_with_one_name_refused(sample_copy, tmp_path):
    (tmp_path / "b").mkdir()
    twin = tmp_path / "b" / sample_copy.name
    twin.write_bytes(sample_copy.read_bytes())
    r = run("rig", sample_copy, twin, "-o", tmp_path / "o")
    assert r.returncode == 2
    assert "would both write sample_person.rig.json" in _one_line(r)


def test_version():
    from importlib.metadata import version

    import scanrig
    r = run("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"scanrig {version('scanrig')}"
    assert version("scanrig") == scanrig.__version__


def test_strict_exits_3_only_when_a_rig_has_warnings(sample_copy, tmp_path):
    from scanrig.jobs import rig_scan
    r = run("rig", sample_copy, "-o", tmp_path, "--strict")
    has_warnings = bool(getattr(rig_scan(sample_copy), "warnings", ()))
    assert r.returncode == (3 if has_warnings else 0), r.stderr


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_bug_in_one_scan_does_not_stop_the_batch(monkeypatch, capsys, tmp_path, jobs):
    import multiprocessing

    from scanrig import cli, survey
    if jobs == "2" and multiprocessing.get_start_method() != "fork":
        pytest.skip("the stand-in reaches the -j processes only when they are forked")

    def rig_one(scan, options, *, progress=None, parallel=False):
        if Path(scan).name == "b.ply":
            raise RuntimeError("a bug")
        return survey.ScanResult(scan, "rigged", f"{options.out_dir}/{Path(scan).stem}.rig.json")
    # the -j 2 processes are forked: they find the stand-in under the real name
    rig_one.__module__, rig_one.__qualname__ = "scanrig.survey", "rig_one"
    monkeypatch.setattr(survey, "rig_one", rig_one)
    code = cli.main(["rig", str(tmp_path / "a.ply"), str(tmp_path / "b.ply"),
                     str(tmp_path / "c.ply"), "-j", jobs, "-o", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 1
    assert [l.split()[1] for l in out.splitlines() if l.startswith("rigged ")] == [
        f"{tmp_path / 'o'}/a.rig.json", f"{tmp_path / 'o'}/c.rig.json"]
    assert "RuntimeError: a bug" in err and "Traceback" in err
    assert "2 of 3 scans rigged; failed: b.ply" in out


def test_strict_exit_3_on_qa_warnings_and_failures_first(monkeypatch, capsys, tmp_path):
    from scanrig import cli, survey

    def rig_one(scan, options, *, progress=None, parallel=False):
        name = Path(scan).stem
        if name == "bad":
            return survey.ScanResult(scan, "refused", "bad.ply: empty")
        warnings = ("limb_asymmetry: left arm 12% longer",) if name == "warn" else ()
        return survey.ScanResult(scan, "rigged", f"{name}.rig.json", warnings=warnings)
    monkeypatch.setattr(survey, "rig_one", rig_one)
    scans = [str(tmp_path / n) for n in ("ok.ply", "warn.ply")]
    assert cli.main(["rig", *scans]) == 0
    assert cli.main(["rig", *scans, "--strict"]) == 3
    assert cli.main(["rig", scans[0], "--strict"]) == 0
    assert cli.main(["rig", *scans, str(tmp_path / "bad.ply"), "--strict"]) == 2
    capsys.readouterr()


def test_a_rig_with_qa_warnings_says_so_in_its_line(sample_copy, tmp_path):
    """The scan's `rigged` line counts the rig's QA warnings and names the landmarks to
    check, the same findings rig.json keeps; --strict then exits 3.  A left knee given 8 cm
    too high (as a mis-click would place it) is one such rig."""
    r = run("rig", sample_copy, "-o", tmp_path / "a")
    assert r.returncode == 0, r.stderr
    doc = json.loads((tmp_path / "a" / "sample_person.rig.json").read_text())
    landmarks = {n: l["position"] for n, l in doc["landmarks"].items()}
    up = {"mm": 80.0, "cm": 8.0, "m": 0.08}[doc["units"]]
    axis = "xyz".index(doc["source"]["up"].lstrip("+-")[-1])
    landmarks["left_knee"][axis] += up if not doc["source"]["up"].startswith("-") else -up
    given = tmp_path / "knee.json"
    given.write_text(json.dumps({"landmarks": {"left_knee": {"position": landmarks["left_knee"]}}}))
    r = run("rig", sample_copy, "--landmarks", given, "-o", tmp_path / "b", "--strict")
    line = [l for l in r.stdout.splitlines() if l.startswith("rigged ")]
    warned = json.loads((tmp_path / "b" / "sample_person.rig.json").read_text())["warnings"]
    assert warned and any("left_knee" in w["landmarks"] for w in warned)
    assert len(line) == 1 and f"{len(warned)} QA warning" in line[0] and "left_knee" in line[0]
    assert r.returncode == 3


@needs_shared
def test_a_body_detection_cannot_finish_is_incomplete_not_refused(sample_copy, tmp_path,
                                                                  monkeypatch, capsys):
    """With the arms' cues failing (as on a body whose arms lie against it to the hand) the
    sample is `incomplete`: exit 4, one line naming the landmarks to place and that an arm
    needs only its armpit and fingertip, nothing written.  Among other scans that rig, the
    summary line lists it apart from the failures; a refused scan still makes the exit 2.
    A landmark file with just the two armpits and fingertips then rigs it (exit 0)."""
    import scanrig.rigging.landmarks as landmarks
    from scanrig import cli
    from scanrig.survey import RigOptions, rig_one

    root = Path(__file__).resolve().parents[2]
    clicks = subprocess.run([sys.executable, str(root.parent / "shared" / "tools" /
                                                 "make_landmarks.py"),
                             str(root / "resources" / sample_copy.name)],
                            check=True, capture_output=True, text=True).stdout
    monkeypatch.setattr(landmarks, "find_arm_tips", lambda *a, **k: {})
    monkeypatch.setattr(landmarks, "_geodesic_arm", lambda *a, **k: None)
    out = tmp_path / "out"
    assert cli.main(["rig", str(sample_copy), "-o", str(out)]) == 4
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "incomplete" in err[0] and "left_elbow" in err[0], err
    assert "each arm needs only its armpit and fingertip" in err[0]
    assert not out.exists() or not any(out.iterdir())
    res = rig_one(str(sample_copy), RigOptions(out_dir=str(out)))
    assert res.status == "incomplete" and res.row()["status"] == "incomplete"
    bad = tmp_path / "bad.ply"
    bad.write_text("not a mesh")
    assert cli.main(["rig", str(sample_copy), str(bad), "-o", str(tmp_path / "o2")]) == 2
    summary = capsys.readouterr().out.splitlines()[-1]
    assert "incomplete" in summary and "failed: bad.ply" in summary, summary
    hints = {n: v for n, v in json.loads(clicks)["landmarks"].items()
             if n in ("left_armpit", "right_armpit", "left_fingertip", "right_fingertip")}
    lm = tmp_path / "hints.json"
    lm.write_text(json.dumps({"landmarks": hints}))
    assert cli.main(["rig", str(sample_copy), "-o", str(out), "--landmarks", str(lm)]) == 0
    doc = json.loads((out / "sample_person.rig.json").read_text())
    assert {n for n, v in doc["landmarks"].items() if v["source"] == "manual"} == set(hints)
    assert doc["landmarks"]["left_elbow"]["source"] == "auto"
