"""``scanrig bench``: time per stage and per whole process, peak memory, joint accuracy
against the reference joints, edit latency and skinning speed."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from scanrig.errors import ScanFileNotFound
from scanrig.frame import UNIT_METRES
from scanrig.machine import cpu_model, load_average, matmul_probe_s
from scanrig.skeleton_def import JOINT_NAMES

if TYPE_CHECKING:                       # the pipeline is imported when a bench runs
    from scanrig.rig import Rig
    from scanrig.rigging.pipeline import ScanModel

__all__ = ["EVAL_JOINTS", "MANUAL_CHECK", "SAMPLE_NAME", "SHARED_WALK", "BUNDLED_WALK",
           "repo_root", "resource_dirs", "shared_dir", "bench_scans", "walk_motion",
           "truth_of", "PROCESS_REPEATS", "compile_bytecode", "time_process", "joint_errors",
           "stage_times", "edit_latency", "TRUNK_JOINTS", "operator_accuracy",
           "manual_accuracy", "paper_snap_errors",
           "LIMB_REGIONS", "SHOULDER_UNIONS", "WALK_SKINNINGS", "walk_volume_change",
           "make_large_scan", "gui_figures", "run_bench"]

#: the joints the accuracy goals are stated for
EVAL_JOINTS: tuple[str, ...] = tuple(
    f"{s}_{p}" for s in ("left", "right")
    for p in ("upperarm", "lowerarm", "hand", "thigh", "calf", "foot")) + ("hips", "neck", "head")
#: landmarks placed by hand in the manual-landmark check, and the joint each marks
MANUAL_CHECK: dict[str, str] = {f"{s}_{lm}": f"{s}_{j}" for s in ("left", "right")
                                for lm, j in (("elbow", "lowerarm"), ("wrist", "hand"),
                                              ("knee", "calf"), ("ankle", "foot"))}


#: the bundled sample scan's file name in ``resources/``
SAMPLE_NAME = "sample_person.ply"
#: the walk the volume check plays: ../shared's CMU walk, else the bundled clip cut from it
SHARED_WALK = Path("motion") / "cmu_131_01_walk.bvh"
BUNDLED_WALK = Path("motion") / "cmu_131_01_walk_clip.bvh"


def repo_root() -> Path | None:
    """The source checkout this module runs from.

    Returns
    -------
    Path or None
        The checkout (an editable install), or None when it runs from an installed copy
        (site-packages).
    """
    root = Path(__file__).resolve().parent.parent
    return root if (root / "pyproject.toml").is_file() and (root / "core").is_dir() else None


def resource_dirs() -> list[Path]:
    """Where the bundled resources can be.

    Returns
    -------
    list of Path
        The checkout's ``resources/``, the data files a wheel installs
        (``sys.prefix/share/scanrig/resources``), the current folder's ``resources/``; only
        the folders that exist, in that order.
    """
    root = repo_root()
    dirs = ([root / "resources"] if root else []) + [
        Path(sys.prefix) / "share" / "scanrig" / "resources", Path.cwd() / "resources"]
    return [d for d in dirs if d.is_dir()]


def shared_dir() -> Path | None:
    """The ``shared`` folder of reference scans and motion.

    Returns
    -------
    Path or None
        ``$SCANRIG_SHARED`` when set, else ``../shared`` beside the current folder, else
        beside the checkout (the first of them holding ``scans/``); None if none.
    """
    env = os.environ.get("SCANRIG_SHARED")
    root = repo_root()
    dirs = ([Path(env)] if env else []) + [Path.cwd().parent / "shared"] + (
        [root.parent / "shared"] if root else [])
    return next((d for d in dirs if (d / "scans").is_dir()), None)


def bench_scans() -> list[Path]:
    """The scans the benchmark rigs.

    Returns
    -------
    list of Path
        The bundled sample and, when present, the shared reference scans
        (``scans/*.ply``, sorted).

    Raises
    ------
    ScanFileNotFound
        When not even the sample is found.
    """
    found = [d / SAMPLE_NAME for d in resource_dirs() if (d / SAMPLE_NAME).is_file()]
    if not found:
        raise ScanFileNotFound(
            f"bench needs the bundled sample {SAMPLE_NAME}: not in "
            f"{', '.join(map(str, resource_dirs())) or 'any resources folder'}; reinstall "
            "scanrig or run from its source folder")
    shared = shared_dir()
    return found[:1] + (sorted((shared / "scans").glob("*.ply")) if shared else [])


def walk_motion() -> Path | None:
    """The walk for the volume check.

    Returns
    -------
    Path or None
        The shared CMU walk, else the bundled clip; None when neither is found.
    """
    shared = shared_dir()
    candidates = ([shared / SHARED_WALK] if shared else []) + [
        d / BUNDLED_WALK for d in resource_dirs()]
    return next((p for p in candidates if p.is_file()), None)


def truth_of(scan: Path) -> dict | None:
    """The ground truth beside a reference scan.

    Parameters
    ----------
    scan : Path
        A scan file, ``NAME.ply``.

    Returns
    -------
    dict or None
        The parsed ``NAME.truth.json`` beside it (``units``, ``joints``, ...), or None
        when there is none.
    """
    t = scan.with_name(scan.stem + ".truth.json")
    return json.loads(t.read_text()) if t.exists() else None


_LAUNCH = """
import sys
from scanrig.cli import main
try:
    rc = main(sys.argv[2:])
finally:
    for line in open('/proc/self/status'):
        if line.startswith('VmHWM:'):
            open(sys.argv[1], 'w').write(line.split()[1])
sys.exit(rc)
"""


#: each scan is rigged this many times as a process, the fastest reported (the issue's
#: "best of 3")
PROCESS_REPEATS = 3


def compile_bytecode() -> bool:
    """Compile scanrig's modules to bytecode where it is installed (``compileall``).

    Python writes a module's bytecode the first time it imports it, and pip compiles a
    package it installs, so a user's ``scanrig rig`` loads bytecode.  Under
    ``PYTHONDONTWRITEBYTECODE`` (set on this project's build machine) nothing is written,
    and every process of an editable install compiled all of scanrig again: 0.1-0.5 s of
    its ``rig``.  The benchmark's process times are a user's, so it compiles first.

    Returns
    -------
    bool
        Whether every module compiled (False where the directory is not writable).
    """
    import compileall
    return bool(compileall.compile_dir(str(Path(__file__).resolve().parent), quiet=2))


def time_process(cli_args: list[str], repeats: int = 1) -> tuple[float, float, int]:
    """Run ``scanrig CLI_ARGS`` as a new process and measure it.

    The peak is the process's own high-water mark (VmHWM), which, unlike the rusage of a
    child, does not count the pages of the forking parent.

    Parameters
    ----------
    cli_args : list of str
        The command line after ``scanrig``.
    repeats : int
        Runs; the fastest is reported (the others' extra time is the machine's other
        work, or a first run's reading of files into the page cache).

    Returns
    -------
    wall : float
        Wall seconds, the fastest run's.
    peak : float
        Peak RSS, MB, the largest (NaN when it could not be read).
    status : int
        The exit status, the last run's.
    """
    walls, peaks = [], []
    for _ in range(max(1, repeats)):
        with tempfile.NamedTemporaryFile(suffix=".hwm", delete=False) as fh:
            hwm = fh.name
        try:
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", _LAUNCH, hwm, *cli_args],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            walls.append(time.perf_counter() - t0)
            text = Path(hwm).read_text().strip()
            peaks.append(float(text) / 1024.0 if text else float("nan"))
        finally:
            os.unlink(hwm)
    return min(walls), max(peaks), proc.returncode


def joint_errors(rig: Rig, truth: dict) -> dict[str, float]:
    """Each joint's distance to the reference joint.

    Parameters
    ----------
    rig : Rig
        The rig to measure.
    truth : dict
        A reference scan's truth (:func:`truth_of`): ``units`` and ``joints`` (name ->
        position in the scan's own frame).

    Returns
    -------
    dict of str to float
        Joint -> distance (mm) to the reference, measured in the scan's own frame, for the
        joints the truth has.
    """
    scale_mm = 1000.0 * UNIT_METRES[truth["units"]]
    out = {}
    for i, n in enumerate(JOINT_NAMES):
        if n in truth["joints"]:
            p = rig.frame.to_source(rig.joints[i])
            out[n] = float(np.linalg.norm(p - np.asarray(truth["joints"][n])) * scale_mm)
    return out


def stage_times(scan: Path) -> tuple[dict[str, float], ScanModel, Rig | None]:
    """In-process stage timings of one scan.

    Parameters
    ----------
    scan : Path
        The scan file.

    Returns
    -------
    timings : dict of str to float
        Stage -> wall seconds (load, the scan model's stages, joints+regions+weights,
        encode outputs).
    model : ScanModel
        The scan's precompute.
    rig : Rig or None
        The automatic rig; None when detection left landmarks missing.
    """
    from scanrig.io.mesh import file_sha256, load_mesh
    from scanrig.io.rigfile import rig_to_dict, skin_bytes
    from scanrig.rigging.pipeline import build_scan_model, landmarks_from_model, make_rig, solve_rig
    t = {}
    t0 = time.perf_counter()
    v, f = load_mesh(scan)
    t["load"] = time.perf_counter() - t0
    model = build_scan_model(v, f, source_file=str(scan), sha256=file_sha256(scan))
    t.update(model.timings)
    if model.missing:                  # detection left landmarks for the operator
        return t, model, None
    t1 = time.perf_counter()
    state, _, _ = solve_rig(model, landmarks_from_model(model))
    rig = make_rig(model, state)
    t["joints+regions+weights"] = time.perf_counter() - t1
    t2 = time.perf_counter()
    skin_bytes(rig.skin)
    json.dumps(rig_to_dict(rig, skin_name="x.skin.npz"))
    t["encode outputs"] = time.perf_counter() - t2
    return t, model, rig


def edit_latency(scan: Path, n: int = 12, seed: int = 0) -> dict:
    """p50/p95 milliseconds of random moves of every landmark through the session.

    Each move is a random offset from the landmark's position (normal, 2 cm standard
    deviation per axis); after each, the rig is read (the weights the edit left for later,
    and the QA), timed apart.

    Parameters
    ----------
    scan : Path
        The scan file to open in a :class:`~scanrig.session.RigSession`.
    n : int
        Moves per landmark.
    seed : int
        The random generator's seed.

    Returns
    -------
    dict
        ``scan``, ``n``, ``per_landmark`` (name -> ``p50_ms``, ``p95_ms``), ``p50_ms`` over
        all moves, ``p95_ms`` and ``worst`` (the landmark with the highest p95),
        ``rig_after_edit_p50_ms`` / ``_p95_ms``; the same by the process's CPU time over
        all threads (``cpu_p50_ms``, ``cpu_p95_ms`` at ``worst_cpu``; on a loaded machine the
        wall clock counts the other processes' turns too) and the ``load_average``; NaNs
        and ``n`` 0 when detection left the rig incomplete.
    """
    from scanrig.session import RigSession
    from scanrig.skeleton_def import LANDMARK_NAMES
    s = RigSession.open(scan)
    rng = np.random.default_rng(seed)
    per: dict[str, dict] = {}
    if not s.complete:
        nan = float("nan")
        return {"scan": scan.name, "n": 0, "per_landmark": {}, "p50_ms": nan, "p95_ms": nan,
                "worst": "", "cpu_p50_ms": nan, "cpu_p95_ms": nan, "worst_cpu": "",
                "load_average": nan, "rig_after_edit_p50_ms": nan,
                "rig_after_edit_p95_ms": nan}
    every, after, cpu = [], [], []
    for name in LANDMARK_NAMES:
        base = s.landmark_info[name].position
        times, cpus = [], []
        for _ in range(n):
            c0 = time.process_time()
            ch = s.move_landmark(name, base + rng.normal(0.0, 0.02, 3), internal=True)
            cpus.append((time.process_time() - c0) * 1000.0)
            times.append(ch.seconds * 1000.0)
            t0 = time.perf_counter()
            s.rig                      # the weights the edit left for later, and the QA
            after.append((time.perf_counter() - t0) * 1000.0)
        while s.can_undo:
            s.undo()
        every += times
        cpu += cpus
        per[name] = {"p50_ms": float(np.percentile(times, 50)),
                     "p95_ms": float(np.percentile(times, 95)),
                     "cpu_p95_ms": float(np.percentile(cpus, 95))}
    worst = max(per, key=lambda k: per[k]["p95_ms"])
    worst_cpu = max(per, key=lambda k: per[k]["cpu_p95_ms"])
    load = load_average()
    return {"scan": scan.name, "n": n, "per_landmark": per,
            "p50_ms": float(np.percentile(every, 50)), "p95_ms": per[worst]["p95_ms"],
            "worst": worst, "cpu_p50_ms": float(np.percentile(cpu, 50)),
            "cpu_p95_ms": per[worst_cpu]["cpu_p95_ms"], "worst_cpu": worst_cpu,
            "load_average": float("nan") if load is None else load,
            "rig_after_edit_p50_ms": float(np.percentile(after, 50)),
            "rig_after_edit_p95_ms": float(np.percentile(after, 95))}


#: the spine and clavicle joints, reported beside the evaluated ones
TRUNK_JOINTS: tuple[str, ...] = ("lowertrunk", "uppertrunk", "left_shoulder", "right_shoulder")


def operator_accuracy(model: ScanModel, scan: Path, truth: dict) -> dict[str, float] | None:
    """Joint error when all 23 landmarks are given where an operator clicks them.

    Parameters
    ----------
    model : ScanModel
        The scan's precompute.
    scan : Path
        The scan file (passed to ``../shared/tools/make_landmarks.py``).
    truth : dict
        The scan's truth (:func:`truth_of`).

    Returns
    -------
    dict of str to float or None
        Joint -> error (mm) of every joint; None when that tool is absent or fails.
    """
    from scanrig.rigging.pipeline import landmarks_from_model, make_rig, solve_rig
    shared = shared_dir()
    tool = shared / "tools" / "make_landmarks.py" if shared else None
    if tool is None or not tool.is_file():
        return None
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "lm.json"
        r = subprocess.run([sys.executable, str(tool), str(scan), str(out)],
                           capture_output=True)
        if r.returncode != 0:
            return None
        doc = json.loads(out.read_text())["landmarks"]
    given = {k: model.frame.to_internal(np.asarray(v["position"], float)) for k, v in doc.items()}
    state, _, _ = solve_rig(model, landmarks_from_model(model, given))
    return joint_errors(make_rig(model, state, qa=False), truth)


def manual_accuracy(model: ScanModel, truth: dict) -> dict[str, float]:
    """Joint error when elbows, wrists, knees and ankles are given by hand.

    Each is placed as an operator clicks it: on the surface next to the reference joint,
    where a ray from the joint square to the limb (forwards for knees, outwards for the
    others) leaves the body.

    Parameters
    ----------
    model : ScanModel
        The scan's precompute.
    truth : dict
        The scan's truth (:func:`truth_of`).

    Returns
    -------
    dict of str to float
        Joint (the values of MANUAL_CHECK) -> error, mm.
    """
    from scanrig.rigging.pipeline import landmarks_from_model, make_rig, ray_surface_hit, solve_rig
    from scanrig.skeleton_def import JOINT_PARENT
    f = model.frame
    given = {}
    for lm, joint in MANUAL_CHECK.items():
        side, part = joint.split("_", 1)
        j = f.to_internal(np.asarray(truth["joints"][joint], float))
        parent = f.to_internal(np.asarray(truth["joints"][JOINT_PARENT[joint]], float))
        axis = j - parent
        axis /= np.linalg.norm(axis)
        sign = 1.0 if side == "left" else -1.0
        out = np.array([0.0, 0.0, 1.0]) if part == "calf" else np.array([sign, 0.0, 0.0])
        out = out - axis * (out @ axis)
        hit = ray_surface_hit(model, j, out)
        given[lm] = hit if hit is not None else model.closest_surface_point(j + 0.1 * out)
    state, _, _ = solve_rig(model, landmarks_from_model(model, given))
    rig = make_rig(model, state)
    errs = joint_errors(rig, truth)
    return {MANUAL_CHECK[k]: errs[MANUAL_CHECK[k]] for k in MANUAL_CHECK}


def paper_snap_errors(model: ScanModel, rig: Rig, truth: dict) -> dict[str, float]:
    """Error of the ball joints had they been placed by the paper's rule.

    The paper's rule is the medial-axis point nearest the joint's landmark: the shoulder
    from the acromion on the upper arm's axis (its cross-section centres between the elbow
    and the armpit), the hip from the hip landmark on the thigh's axis (between the knee
    and the crotch).  The baseline the cap and crotch placement is measured against.

    Parameters
    ----------
    model : ScanModel
        The scan's precompute.
    rig : Rig
        The rig whose landmarks are used.
    truth : dict
        The scan's truth (:func:`truth_of`).

    Returns
    -------
    dict of str to float
        ``{side}_upperarm`` and ``{side}_thigh`` -> error, mm (a joint whose axis has no
        section is left out).
    """
    from scanrig.rigging.medial_axis import closest_point_on_polyline
    from scanrig.rigging.skeleton import MAX_DIAMETER, thigh_axis
    f = model.frame
    scale_mm = 1000.0 * UNIT_METRES[truth["units"]]
    L = {n: lm.position for n, lm in rig.landmarks.items()}
    body, H = model.body, model.body.height
    out = {}
    for side in ("left", "right"):
        elbow, pit = L[f"{side}_elbow"], L[f"{side}_armpit"]
        centres = []
        for t in np.linspace(0.0, 1.0, 12):
            p = elbow + t * (pit - elbow)
            s = body.horizontal(p[1], p, max_radius=MAX_DIAMETER["upperarm"] * H)
            if not s.empty:
                centres.append(s.centre)
        at, d, _, _ = thigh_axis(body, L, side)
        knee_y = L[f"{side}_knee"][1]
        leg = np.stack([at + d * ((knee_y - at[1]) / max(d[1], 1e-6)), at])
        for joint, axis, lm in ((f"{side}_upperarm", np.array(centres).reshape(-1, 3),
                                 f"{side}_acromion"), (f"{side}_thigh", leg, f"{side}_hip")):
            if len(axis) == 0:
                continue
            q, _ = closest_point_on_polyline(axis, L[lm])
            out[joint] = float(np.linalg.norm(f.to_source(q) - np.asarray(truth["joints"][joint]))
                               * scale_mm)
    return out


#: the limb regions whose volume the walk check measures
LIMB_REGIONS: tuple[str, ...] = tuple(f"{s}_{p}" for s in ("left", "right")
                     for p in ("upperarm", "lowerarm", "thigh", "calf"))


#: the shoulders, measured as one closed surface with the upper arm: a clavicle region alone
#: is an open patch on the trunk whose cut is most of its outline, so its "volume" is that of
#: its caps (30-300 % change with any skinning); with the upper arm it is the arm's whole root,
#: closed at the trunk and at the elbow.  Name -> the regions it joins.
SHOULDER_UNIONS: dict[str, tuple[str, ...]] = {
    f"{s}_shoulder+upperarm": (f"{s}_shoulder", f"{s}_upperarm") for s in ("left", "right")}
#: the skinnings the walk check poses: linear blend, dual quaternions, optimized centres of
#: rotation (scanrig.motion.cor)
WALK_SKINNINGS: tuple[str, ...] = ("lbs", "dqs", "cor")


def walk_volume_change(rig: Rig, motion_path: Path, *, frames: int = 60) -> dict:
    """Largest relative volume change of each limb region over a walk, LBS, DQS and CoR.

    Parameters
    ----------
    rig : Rig
        The rig to pose.
    motion_path : Path
        A BVH file, retargeted onto the rig.
    frames : int
        At most this many frames, evenly spaced over the clip, are posed.

    Returns
    -------
    dict
        For each of WALK_SKINNINGS (``lbs``, ``dqs``, ``cor``): region (LIMB_REGIONS, then
        the SHOULDER_UNIONS) -> largest absolute relative volume change; ``motion``: the
        clip's file name.
    """
    from scanrig.geometry import kept_faces, vertex_normals
    from scanrig.io.bvh import read_bvh
    from scanrig.motion.cor import CorBinding, rotation_centers
    from scanrig.motion.retarget import retarget
    from scanrig.motion.skinning import SkinBinding, animation_transforms, limb_volume_change
    from scanrig.skeleton_def import JOINT_INDEX
    kept = rig.kept
    faces = kept_faces(rig.faces, kept)
    V = rig.vertices[kept]
    normals = vertex_normals(rig.vertices, rig.faces)[kept]
    bones, weights = rig.skin.bones[kept], rig.skin.weights[kept]
    bind = SkinBinding.build(V, normals, bones, weights)
    cor = CorBinding.build(V, normals, bones, weights,
                           rotation_centers(V, faces, bones, weights))
    region = np.asarray(rig.skin.region[kept])
    joined = region.copy()                  # each union relabelled as its last region
    for parts in SHOULDER_UNIONS.values():
        joined[np.isin(region, [JOINT_INDEX[p] for p in parts])] = JOINT_INDEX[parts[-1]]
    anim = retarget(read_bvh(motion_path), rig)
    mats = animation_transforms(anim, rig.joints)
    pick = np.linspace(0, len(mats) - 1, min(frames, len(mats))).astype(int)
    pose = {"lbs": bind.lbs, "dqs": bind.dqs, "cor": cor.apply}
    out: dict = {}
    for method in WALK_SKINNINGS:
        posed = np.stack([pose[method](mats[f])[0] for f in pick])
        ch = limb_volume_change(V, posed, faces, region, regions=LIMB_REGIONS)
        union = limb_volume_change(V, posed, faces, joined,
                                   regions=[p[-1] for p in SHOULDER_UNIONS.values()])
        ch.update({name: union[parts[-1]] for name, parts in SHOULDER_UNIONS.items()})
        out[method] = {k: float(np.nanmax(np.abs(v))) if np.isfinite(v).any() else float("nan")
                       for k, v in ch.items()}
    out["motion"] = motion_path.name
    return out


def make_large_scan(path: Path, source: Path, target_triangles: int = 2_000_000) -> int:
    """Write a scan of about ``target_triangles`` triangles.

    ``source`` is subdivided 1-to-4 until it is at least a quarter of the target, then
    enough faces are split at their centroid.

    Parameters
    ----------
    path : Path
        The PLY file to write.
    source : Path
        The scan to subdivide.
    target_triangles : int
        The triangle count aimed at.

    Returns
    -------
    int
        The number of triangles written.
    """
    from scanrig.io.mesh import load_mesh, write_ply
    v, f = load_mesh(source)
    while len(f) * 4 <= target_triangles:
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        e.sort(axis=1)
        key = e[:, 0] * len(v) + e[:, 1]
        uniq, inv = np.unique(key, return_inverse=True)
        mids = 0.5 * (v[uniq // len(v)] + v[uniq % len(v)])
        m = inv.reshape(3, -1).T + len(v)
        v = np.concatenate([v, mids])
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
        f = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                            np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)])
    extra = max(0, (target_triangles - len(f)) // 2)
    if extra:
        sel = f[:extra]
        cen = v[sel].mean(axis=1)
        ci = np.arange(len(v), len(v) + extra)
        v = np.concatenate([v, cen])
        f = np.concatenate([f[extra:], np.stack([sel[:, 0], sel[:, 1], ci], 1),
                            np.stack([sel[:, 1], sel[:, 2], ci], 1),
                            np.stack([sel[:, 2], sel[:, 0], ci], 1)])
    write_ply(path, v, f)
    return len(f)


def _fmt_table(rows: list[list], header: list[str]) -> str:
    cols = [header] + [[str(c) for c in r] for r in rows]
    w = [max(len(r[i]) for r in cols) for i in range(len(header))]

    def line(r):
        return "| " + " | ".join(c.ljust(w[i]) for i, c in enumerate(r)) + " |"
    return "\n".join([line(header), "|" + "|".join("-" * (x + 2) for x in w) + "|"] +
                     [line(r) for r in cols[1:]])


def gui_figures(timeout: float = 900.0) -> dict:
    """The window's figures, from ``python -m scanrig_gui.bench_gui --json``.

    It runs as its own process so that ``scanrig`` never imports Qt.

    Parameters
    ----------
    timeout : float
        Seconds the GUI benchmark may take.

    Returns
    -------
    dict
        drag_frame_ms_p50 / _p95, playback_fps...; or ``{"error": one line}`` when it
        cannot run (no GUI extras, no X server or Xvfb) or times out.
    """
    try:
        proc = subprocess.run([sys.executable, "-m", "scanrig_gui.bench_gui", "--json"],
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"error": f"the GUI benchmark took over {timeout:.0f} s"}
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()]
        return {"error": lines[-1] if lines else f"exit status {proc.returncode}"}
    return json.loads(proc.stdout)["gui"]


def run_bench(*, json_out: bool = False, quick: bool = False, large: bool = False,
              gui: bool = False) -> int:
    """Run the benchmark and print its report (``scanrig bench``).

    Every scan of :func:`bench_scans` is rigged as its own process (wall time, peak
    memory) and in process (stage times, joint accuracy against its truth, the manual and
    operator landmark checks); then the edit latency, the skinning speed, the walk's limb
    volumes and, on request, a large scan and the GUI's figures.  Per-scan lines go to
    stderr as they finish.

    Parameters
    ----------
    json_out : bool
        Print the report as JSON instead of tables.
    quick : bool
        The bundled sample only (and the edit latency on it).
    large : bool
        Also rig a scan of about 2 million triangles made from the dense reference scan.
    gui : bool
        Also measure the window (:func:`gui_figures`).

    Returns
    -------
    int
        The exit status, 0.

    Raises
    ------
    ScanFileNotFound
        When not even the bundled sample is found.
    """
    scans = bench_scans()
    if quick:
        scans = scans[:1]
    report: dict = {"scans": [], "machine": {"cpus": os.cpu_count(), "cpu_model": cpu_model(),
                                             "matmul_2000_s": matmul_probe_s(),
                                             "load_average": load_average()}}
    all_err: list[float] = []
    trunk_err: list[float] = []
    manual_err: list[float] = []
    operator_err: list[float] = []
    operator_trunk: list[float] = []
    report["machine"]["bytecode"] = compile_bytecode()
    with tempfile.TemporaryDirectory() as tmp:
        for scan in scans:
            wall, rss, status = time_process(["rig", str(scan), "-o", tmp],
                                             repeats=PROCESS_REPEATS)
            stages, model, rig = stage_times(scan)
            if scan == scans[0]:
                first_rig = rig                 # the sample, reused for the walk below
            row = {"scan": scan.name, "triangles": int(len(model.scan.faces)),
                   "process_s": wall, "peak_rss_mb": rss, "exit": status, "stages_s": stages,
                   "missing": sorted(model.missing)}
            truth = truth_of(scan)
            if truth is not None:
                op = operator_accuracy(model, scan, truth)
                if op is not None:
                    row["operator_error_mm"] = op
                    row["operator_median_mm"] = float(np.median([op[j] for j in EVAL_JOINTS]))
                    operator_err += [op[j] for j in EVAL_JOINTS]
                    operator_trunk += [op[j] for j in TRUNK_JOINTS]
            if truth is not None and rig is not None:
                errs = joint_errors(rig, truth)
                ev = [errs[j] for j in EVAL_JOINTS]
                all_err += ev
                trunk_err += [errs[j] for j in TRUNK_JOINTS]
                row["joint_error_mm"] = errs
                row["eval_median_mm"] = float(np.median(ev))
                row["eval_max_mm"] = float(np.max(ev))
                row["eval_worst"] = max(EVAL_JOINTS, key=lambda j: errs[j])
                m = manual_accuracy(model, truth)
                manual_err += list(m.values())
                row["paper_snap_mm"] = paper_snap_errors(model, rig, truth)
                row["manual_median_mm"] = float(np.median(list(m.values())))
            report["scans"].append(row)
            if not json_out:
                print(f"  {scan.name}: {wall:.2f} s, {rss:.0f} MB"
                      + (f", median {row['eval_median_mm']:.1f} mm, max {row['eval_max_mm']:.1f}"
                         f" mm ({row['eval_worst']})" if "eval_median_mm" in row else "")
                      + (f", {len(row['missing'])} landmarks missing" if row["missing"] else ""),
                      file=sys.stderr)
        if all_err:
            a = np.array(all_err)
            report["accuracy"] = {"joints": list(EVAL_JOINTS), "n": int(a.size),
                                  "median_mm": float(np.median(a)),
                                  "p95_mm": float(np.percentile(a, 95)),
                                  "max_mm": float(a.max()),
                                  "manual_median_mm": float(np.median(manual_err)),
                                  "trunk_median_mm": float(np.median(trunk_err))}
        if operator_err:
            o = np.array(operator_err)
            report["operator_accuracy"] = {
                "n": int(o.size), "median_mm": float(np.median(o)),
                "p95_mm": float(np.percentile(o, 95)), "max_mm": float(o.max()),
                "trunk_median_mm": float(np.median(operator_trunk))}
        report["incomplete"] = [r["scan"] for r in report["scans"] if r["missing"]]
        edit_scan = next((s for s in scans if s.name == "adult_male.ply"), scans[0])
        if quick:
            edit_scan = scans[0]
        report["edit_latency"] = edit_latency(edit_scan)
        from scanrig.motion.skinning import benchmark_skinning
        report["skinning"] = benchmark_skinning(first_rig)   # the sample's rig, tiled
        from scanrig.motion.cor import benchmark_cor
        report["skinning_cor"] = benchmark_cor(first_rig)    # the same tiling and poses
        walk = walk_motion()
        if walk is not None:
            report["walk_volume"] = walk_volume_change(first_rig, walk)
        if large:
            dense = next((s for s in scans if "dense" in s.name), scans[0])
            big = Path(tmp) / "large_2m.ply"
            n = make_large_scan(big, dense)
            wall, rss, status = time_process(["rig", str(big), "-o", tmp])
            report["large"] = {"triangles": n, "process_s": wall, "peak_rss_mb": rss,
                               "exit": status}
    if gui:
        report["gui"] = gui_figures()
    if json_out:
        print(json.dumps(report, indent=1))
        return 0
    rows = []
    for r in report["scans"]:
        st = r["stages_s"]
        rows.append([r["scan"], r["triangles"], f"{r['process_s']:.2f}", f"{r['peak_rss_mb']:.0f}",
                     f"{st.get('load', 0):.2f}", f"{st.get('normalise', 0):.2f}",
                     f"{st.get('sections', 0):.2f}",
                     f"{st.get('landmarks', 0):.2f}", f"{st.get('simplify', 0):.2f}",
                     f"{st.get('joints+regions+weights', 0):.2f}",
                     f"{r.get('eval_median_mm', float('nan')):.1f}",
                     f"{r.get('eval_max_mm', float('nan')):.1f}",
                     f"{r.get('manual_median_mm', float('nan')):.1f}",
                     f"{r.get('operator_median_mm', float('nan')):.1f}",
                     str(len(r["missing"])) if r["missing"] else ""])
    m = report["machine"]
    load = m.get("load_average")
    print(f"machine: {m.get('cpus')} CPUs, {m.get('cpu_model') or 'model unknown'}; a 2000x2000 "
          f"matrix product {m.get('matmul_2000_s', float('nan')):.3f} s; load average "
          f"{'n/a' if load is None else f'{load:.2f}'} at the start")
    print(f"process s: the fastest of {PROCESS_REPEATS} runs of scanrig rig, bytecode "
          f"compiled ({'yes' if report['machine'].get('bytecode') else 'not everywhere'})")
    print(_fmt_table(rows, ["scan", "triangles", "process s", "peak MB", "load", "normalise",
                            "sections", "landmarks", "simplify", "solve", "median mm",
                            "max mm", "manual median mm", "operator median mm", "missing"]))
    if "accuracy" in report:
        a = report["accuracy"]
        print(f"\njoint accuracy over {a['n']} joints ({', '.join(EVAL_JOINTS)}): median "
              f"{a['median_mm']:.1f} mm, p95 {a['p95_mm']:.1f} mm, max {a['max_mm']:.1f} mm; "
              f"with elbows/wrists/knees/ankles given by hand: median "
              f"{a['manual_median_mm']:.1f} mm; "
              f"trunk joints ({', '.join(TRUNK_JOINTS)}) median {a['trunk_median_mm']:.1f} mm")
        per = {j: [r["joint_error_mm"][j] for r in report["scans"] if "joint_error_mm" in r]
               for j in JOINT_NAMES}
        paper = {j: [r["paper_snap_mm"][j] for r in report["scans"] if "paper_snap_mm" in r]
                 for j in per if j in report["scans"][0].get("paper_snap_mm", {})}
        print("\n" + _fmt_table(
            [[j, f"{np.median(v):.1f}", f"{np.max(v):.1f}",
              f"{np.median(paper[j]):.1f} / {np.max(paper[j]):.1f}" if j in paper else ""]
             for j, v in per.items()],
            ["joint", "median mm", "max mm", "paper's nearest-axis snap: median / max mm"]))
    e = report["edit_latency"]
    print(f"\nedit latency ({e['n']} moves of each of the 23 landmarks on {e['scan']}): "
          f"p50 {e['p50_ms']:.1f} ms; worst landmark's p95 {e['p95_ms']:.1f} ms ({e['worst']}); "
          f"CPU p50 {e.get('cpu_p50_ms', float('nan')):.1f} ms, worst p95 "
          f"{e.get('cpu_p95_ms', float('nan')):.1f} ms ({e.get('worst_cpu', '')}) at load "
          f"{e.get('load_average', float('nan')):.1f}; "
          f"then the rig with the weights the edit left and its QA: p50 "
          f"{e.get('rig_after_edit_p50_ms', float('nan')):.1f} ms, p95 "
          f"{e.get('rig_after_edit_p95_ms', float('nan')):.1f} ms")
    if report.get("incomplete"):
        print(f"detection left landmarks for the operator on: {', '.join(report['incomplete'])}")
    if "operator_accuracy" in report:
        o = report["operator_accuracy"]
        print(f"with all 23 landmarks placed as an operator does (make_landmarks.py), over "
              f"{o['n']} joints: median {o['median_mm']:.1f} mm, p95 {o['p95_mm']:.1f} mm, max "
              f"{o['max_mm']:.1f} mm; trunk joints median {o['trunk_median_mm']:.1f} mm")
    sk = report["skinning"]
    print(f"skinning the sample's rig tiled to {sk['n_vertices']} vertices "
          f"({sk['mean_influences']:.2f} influences per vertex), positions and normals in "
          f"the plan's vertex order, as playback shows them: LBS {sk['lbs_ms']:.2f} ms/frame "
          f"({sk['lbs_vertices_per_s'] / 1e6:.1f} M vertices/s; CPU "
          f"{sk['lbs_cpu_ms']:.2f} ms, {sk['lbs_cpu_vertices_per_s'] / 1e6:.1f} M vertices/s), "
          f"DQS {sk['dqs_ms']:.1f} ms/frame ({sk['dqs_vertices_per_s'] / 1e6:.1f} M vertices/s); "
          f"{sk['n_bone_sets']} bone sets in {sk['n_chunks']} chunks, one thread (in input "
          f"vertex order {sk['lbs_input_order_ms']:.2f} ms; the process's first frame, the "
          f"kernel's compilation or its load from the cache included, "
          f"{sk['lbs_first_frame_ms']:.0f} ms), load average "
          + "/".join("?" if x is None else f"{x:.1f}" for x in sk["load_average"]))
    if "skinning_cor" in report:
        sc = report["skinning_cor"]
        print(f"CoR skinning, the same vertices and poses: {sc['cor_ms']:.1f} ms/frame "
              f"({sc['cor_vertices_per_s'] / 1e6:.1f} M vertices/s); its centres of rotation "
              f"{sc['centers_s']:.2f} s CPU once per rig")
    if "walk_volume" in report:
        wv = report["walk_volume"]
        print(f"\nlargest volume change of each limb over {wv['motion']} (sampled frames):")
        print(_fmt_table([[r] + [f"{100 * wv[m][r]:.1f} %" for m in WALK_SKINNINGS]
                          for r in (*LIMB_REGIONS, *SHOULDER_UNIONS)],
                         ["region", "LBS", "DQS", "CoR"]))
    if "large" in report:
        lg = report["large"]
        print(f"large scan ({lg['triangles']} triangles): {lg['process_s']:.1f} s, "
              f"peak {lg['peak_rss_mb']:.0f} MB, exit {lg['exit']}")
    if "gui" in report:
        g = report["gui"]
        if "error" in g:
            print(f"GUI: not measured: {g['error']}")
        else:
            print(f"GUI on {g['scan']}, viewport {g['view_px'][0]}x{g['view_px'][1]}: drag step "
                  f"to pixels p50 {g['drag_frame_ms_p50']:.1f} ms, p95 "
                  f"{g['drag_frame_ms_p95']:.1f} ms; playback {g.get('playback_fps', 0):.1f} fps")
    return 0
