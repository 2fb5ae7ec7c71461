"""The rig session: one stateful object that holds a scan, its landmarks and its rig, knows
what each edit makes stale, and keeps the undo stack.  Plain Python: the GUI and scripts
drive it the same way.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from scanrig.commands import SetLandmarks, UndoStack
from scanrig.errors import LandmarkError, ScanRigError
from scanrig.frame import Frame
from scanrig.io.rigfile import read_rig_document, scan_path_of, scan_stem
from scanrig.jobs import open_scan
from scanrig.rig import Landmark, Plane, Rig
from scanrig.rigging.landmarks import ARM_LANDMARKS
from scanrig.rigging.pipeline import (
    LANDMARK_PRODUCTS,
    SCAN_PRODUCTS,
    ScanModel,
    follow_placed,
    hinted_arms,
    landmarks_from_model,
    make_rig,
    missing_landmarks,
    planes_in_order,
    propose_landmarks,
    refresh_weights,
    solve_rig,
)
from scanrig.rigging.qa import check_landmarks, doubted_landmarks
from scanrig.skeleton_def import JOINT_NAMES, LANDMARK_NAMES

__all__ = ["Change", "PLACE_ORDER", "RigSession"]

Progress = Callable[[float, str], None] | None


@dataclass(frozen=True)
class Change:
    """What one edit did.

    Parameters
    ----------
    recomputed : frozenset of str
        The products recomputed (never anything in SCAN_PRODUCTS for a landmark edit;
        "weights" only when they were computed with the edit).
    landmarks : frozenset of str
        The landmarks whose position or source changed.
    joints : frozenset of str
        The joints that moved.
    regions_changed : bool
        Whether any vertex changed region.
    seconds : float
        Wall time of the recompute.
    """
    recomputed: frozenset
    landmarks: frozenset
    joints: frozenset
    regions_changed: bool
    seconds: float


#: the order in which missing landmarks are proposed for placing: those that split the body
#: into its parts first, then the ends of the limbs, then the joints
PLACE_ORDER: tuple[str, ...] = (
    "crotch", "left_armpit", "right_armpit", "head_top", "left_fingertip", "right_fingertip",
    "left_toe", "right_toe", "left_acromion", "right_acromion", "neck", "chest", "waist",
    "left_hip", "right_hip", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
    "left_knee", "right_knee", "left_ankle", "right_ankle")
assert set(PLACE_ORDER) == set(LANDMARK_NAMES)


def _placed(landmarks: Mapping[str, Landmark]) -> dict[str, NDArray[np.float64]]:
    """Name -> position of the landmarks placed by hand (not detection's)."""
    return {n: lm.position for n, lm in landmarks.items() if lm.source != "auto"}


class RigSession:
    """A scan being rigged: its model, its landmarks, its rig and the undo stack.

    See docs/CONTRACTS.md for the API.  Most callers use :meth:`open`.

    Parameters
    ----------
    model : ScanModel
        The scan's once-per-scan precompute (:func:`scanrig.jobs.open_scan`).
    landmarks : mapping of str to Landmark
        The placed landmarks, internal frame (complete or not: the rig is solved once all
        are placed).
    scan_path : Path
        The scan file (outputs go beside it by default).
    rig_path : Path, optional
        The rig.json it was opened from or last saved to (None for a new rig).
    """

    SCAN_PRODUCTS = SCAN_PRODUCTS
    LANDMARK_PRODUCTS = LANDMARK_PRODUCTS

    def __init__(self, model: ScanModel, landmarks: Mapping[str, Landmark], *,
                 scan_path: Path, rig_path: Path | None = None) -> None:
        self._model = model
        self._landmarks: dict[str, Landmark] = dict(landmarks)
        self._state = None
        self._rig: Rig | None = None
        self._doubted: frozenset = frozenset()   # the last built rig's doubted landmarks
        # a detected armpit given where detection alone misses it: an arm proposed unseen,
        # with no operator (the CLI's rig, and its rig.json; an arm found from two clicks
        # has its armpit placed); a reset proposes such an arm again
        self._unseen_arms = any(
            n in model.missing and self._landmarks.get(n) is not None
            and self._landmarks[n].source == "auto" for n in ("left_armpit", "right_armpit"))
        # the operator asked for such proposals in this session (propose_unseen_arms): an
        # autosave says so, for a restore to make them again
        self._asked_arms = False
        if not missing_landmarks(self._landmarks):
            self._state, _, _ = solve_rig(model, self._landmarks)
        self.scan_path = Path(scan_path)
        self.rig_path = rig_path
        self._stack = UndoStack()
        self._listeners: list[Callable[[Change], None]] = []
        self._clean_top = None              # the undo stack's top when last saved/opened
        self._drag_ids = itertools.count(1)

    # ------------------------------------------------------------------ opening
    @classmethod
    def open(cls, path: str | Path, *, units: str | None = None, up: str | None = None,
             landmarks: Mapping[str, ArrayLike] | None = None,
             progress: Progress = None, parallel: bool = False) -> "RigSession":
        """Open a scan (auto-rig it) or a saved NAME.rig.json (exactly as it was saved).

        Any file that loads as one body opens, whatever detection finds: the landmarks it
        could not place are in :attr:`missing`, and the rig appears once they are placed.

        Parameters
        ----------
        path : str or Path
            A scan file, or a ``NAME.rig.json`` (its scan is found from it; its units, up
            axis and landmarks are used, ``units``, ``up`` and ``landmarks`` are not).
        units : str, optional
            The scan's units; detected by default.
        up : str, optional
            The scan's up axis; detected by default.
        landmarks : mapping of str to (3,) float64, optional
            Given landmarks (the manual fallback) in the scan's frame and units.
        progress : callable, optional
            ``progress(fraction in [0, 1], text)``.
        parallel : bool
            Simplify the scan on another core while its landmarks are detected (see
            :func:`scanrig.jobs.open_scan`).

        Returns
        -------
        RigSession
            The session, clean (no edits).

        Raises
        ------
        ScanError
            For a mesh that is not a body (and for unreadable files).
        ScanFileNotFound
            For a missing scan, or a rig.json whose scan is not beside it.
        RigFileError
            For a malformed rig.json.
        LandmarkError
            For given landmarks with unknown names or positions that are not 3 numbers.
        """
        path = Path(path)
        if path.name.endswith(".rig.json"):
            doc = read_rig_document(path)
            scan = scan_path_of(path, doc)
            model = open_scan(scan, units=doc["units"],
                              up=doc["source"].get("up") or None, progress=progress,
                              parallel=parallel)
            lms = dict(model.auto_landmarks)
            for n, (p, src, conf) in doc["landmarks"].items():
                lms[n] = Landmark(model.frame.to_internal(p), src, conf)
            return cls(model, lms, scan_path=scan, rig_path=path)
        model = open_scan(path, units=units, up=up, progress=progress, parallel=parallel)
        given = None
        if landmarks:
            given = {k: model.frame.to_internal(np.asarray(v, float)) for k, v in landmarks.items()}
        return cls(model, landmarks_from_model(model, given), scan_path=path)

    # ------------------------------------------------------------------ read-outs
    @property
    def model(self) -> ScanModel:
        """The scan's once-per-scan precompute."""
        return self._model

    @property
    def rig(self) -> Rig | None:
        """The current rig, internal frame, with its weights and QA warnings, or None.

        None until every landmark is placed.  An edit leaves the weights of the regions it
        touched for later (as a drag's heavy work waits for its end): they, and the QA, are
        computed here, once per edit, when the rig is first asked for.
        """
        if self._state is None:
            return None
        if self._rig is None:
            self._state = refresh_weights(self._model, self._state)
            self._rig = make_rig(self._model, self._state)          # with its QA
        return self._rig

    @property
    def doubted_landmarks(self) -> frozenset:
        """The detected landmarks the QA warns about, without building the rig.

        They are ``qa.doubted_landmarks`` of the rig's warnings; while an edit's rig waits to
        be asked for, those of the last rig built that are still detected.
        """
        if self._rig is not None:
            self._doubted = doubted_landmarks(self._rig.warnings)
        return frozenset(n for n in self._doubted
                         if n in self._landmarks and self._landmarks[n].source == "auto")

    @property
    def pending_weights(self) -> frozenset:
        """Regions whose weights the last edits left for later.

        They are computed when :attr:`rig` is next asked for.
        """
        return frozenset() if self._state is None else self._state.stale

    @property
    def complete(self) -> bool:
        """True once the landmarks suffice for a full rig (then :attr:`rig` exists)."""
        return self._state is not None

    @property
    def missing(self) -> dict[str, str]:
        """Landmark name -> why it is missing, for the landmarks not placed yet."""
        return {n: self._model.missing.get(n, "not placed")
                for n in missing_landmarks(self._landmarks)}

    def next_missing(self) -> str | None:
        """The missing landmark to place next.

        Returns
        -------
        str or None
            The first missing one in PLACE_ORDER: the ones that split the body first
            (crotch, armpits, ends of the limbs), then the joints' landmarks; None when
            none is missing.
        """
        m = self.missing
        return next((n for n in PLACE_ORDER if n in m), None)

    @property
    def unproposed_arms(self) -> tuple[str, ...]:
        """The arms :meth:`propose_unseen_arms` may propose, as a tuple of sides.

        ``"left"`` and/or ``"right"``: each an arm detection missed (nothing saw it leave the
        trunk) whose landmarks are all missing now (none placed, none proposed).  Whether
        detection has a proposal for it is known only when asked (its trace from the
        fingertip must rise past the hand)."""
        return self._unproposed_in(self._landmarks)

    @property
    def mesh(self) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
        """The scan as loaded: vertices, faces and which vertices are the body.

        (vertices (n, 3) float64 internal frame, faces (m, 3) int64, kept (n,) bool),
        available whether or not the rig is complete.
        """
        sc = self._model.scan
        return sc.vertices, sc.faces, sc.kept

    @property
    def frame(self) -> Frame:
        """The map between the scan's own frame and the internal one."""
        return self._model.frame

    @property
    def units(self) -> str:
        """The scan's units: "mm", "cm" or "m"."""
        return self._model.frame.units

    @property
    def landmark_info(self) -> dict[str, Landmark]:
        """name -> Landmark (internal frame) for every placed landmark."""
        return dict(self._landmarks)

    @property
    def landmarks(self) -> dict[str, NDArray[np.float64]]:
        """name -> (3,) in the scan's frame and units, for every placed landmark."""
        f = self._model.frame
        return {n: f.to_source(l.position) for n, l in self._landmarks.items()}

    @property
    def joints(self) -> dict[str, NDArray[np.float64]]:
        """name -> (3,) in the scan's frame and units; empty until the rig is complete."""
        if self._state is None:
            return {}
        f = self._model.frame
        return {n: f.to_source(self._state.joints[i]) for i, n in enumerate(JOINT_NAMES)}

    @property
    def region_names(self) -> tuple[str, ...]:
        """The regions' names, which :attr:`vertex_regions` indexes (JOINT_NAMES)."""
        return JOINT_NAMES

    @property
    def vertex_regions(self) -> NDArray[np.int16]:
        """(n,) int16 region per source vertex (all -1 until the rig is complete)."""
        if self._state is None:
            return np.full(len(self._model.scan.vertices), -1, dtype=np.int16)
        return self._state.skin.region

    @property
    def region_counts(self) -> dict[str, int]:
        """Region name -> how many source vertices it holds (all 0 until complete)."""
        r = self.vertex_regions
        c = np.bincount(r[r >= 0], minlength=len(JOINT_NAMES))
        return {n: int(c[i]) for i, n in enumerate(JOINT_NAMES)}

    @property
    def medial_axes(self) -> dict[str, NDArray[np.float64]]:
        """Part -> (k, 3) float64 polyline (internal frame) through the part's joints.

        Empty until the rig is complete.
        """
        return {} if self._state is None else self._state.medial_axes

    @property
    def simplified(self) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The simplified mesh regions are grown on.

        (vertices (k, 3) float64 internal frame, faces (l, 3) int64).
        """
        return self._model.simp_vertices, self._model.simp_faces

    @property
    def planes(self) -> tuple[Plane, ...]:
        """The separating planes, in a fixed order; () until the rig is complete."""
        return () if self._state is None else planes_in_order(self._state.planes)

    @property
    def warnings(self) -> tuple:
        """The QA findings (scanrig.rigging.qa.QAWarning) of the current rig.

        While it is incomplete, the one finding that names the missing landmarks.
        """
        rig = self.rig
        if rig is None:
            return tuple(check_landmarks(self.missing))
        return tuple(rig.warnings)

    @property
    def undo_label(self) -> str | None:
        """What undo would revert, e.g. "move left_knee" (None when nothing)."""
        c = self._stack.next_undo
        return None if c is None else c.label

    @property
    def redo_label(self) -> str | None:
        """What redo would apply again (None when nothing)."""
        c = self._stack.next_redo
        return None if c is None else c.label

    @property
    def can_undo(self) -> bool:
        """Whether there is an edit to undo."""
        return self._stack.can_undo

    @property
    def can_redo(self) -> bool:
        """Whether there is an undone edit to redo."""
        return self._stack.can_redo

    @property
    def dirty(self) -> bool:
        """Edits since the last open or save (undoing back to that state makes it clean)."""
        return self._stack.top is not self._clean_top

    def closest_surface_point(self, xyz_internal: ArrayLike) -> NDArray[np.float64]:
        """The point of the scan's surface nearest to a point.

        Parameters
        ----------
        xyz_internal : (3,) float64
            A point in the internal frame.

        Returns
        -------
        (3,) float64
            The nearest surface point, internal frame.
        """
        return self._model.closest_surface_point(np.asarray(xyz_internal, float))

    # ------------------------------------------------------------------ observers
    def subscribe(self, callback: Callable[[Change], None]) -> None:
        """Be told of every edit, undo and redo (once per callback).

        Parameters
        ----------
        callback : callable
            Called with the :class:`Change` after each one.
        """
        if callback not in self._listeners:
            self._listeners.append(callback)

    def unsubscribe(self, callback: Callable[[Change], None]) -> None:
        """Stop telling a callback (nothing if it was not subscribed).

        Parameters
        ----------
        callback : callable
            As given to :meth:`subscribe`.
        """
        if callback in self._listeners:
            self._listeners.remove(callback)

    def _emit(self, change: Change) -> None:
        for cb in list(self._listeners):
            cb(change)

    # ------------------------------------------------------------------ edits
    def new_drag_id(self) -> int:
        """A new drag's id: the moves given it merge into one undo step.

        Returns
        -------
        int
            1, 2, 3, ... in this session.
        """
        return next(self._drag_ids)

    def _check_name(self, name: str) -> None:
        if name not in LANDMARK_NAMES:
            raise LandmarkError(f"unknown landmark {name!r}: expected one of "
                                f"{', '.join(LANDMARK_NAMES)}")

    def move_landmark(self, name: str, xyz: ArrayLike, *, internal: bool = False,
                      drag_id: int | None = None) -> Change:
        """Move (or place) a landmark, snapped onto the surface and marked manual.

        Parameters
        ----------
        name : str
            A name in LANDMARK_NAMES.
        xyz : (3,) float64
            The new position: the scan's frame and units, or the internal frame with
            ``internal``.
        internal : bool
            Whether ``xyz`` is in the internal frame.
        drag_id : int, optional
            The drag this move belongs to (:meth:`new_drag_id`): the moves of one drag are
            one undo step.  None: a step of its own.

        Returns
        -------
        Change
            What the edit recomputed.

        Raises
        ------
        LandmarkError
            For an unknown name or a position that is not 3 finite numbers.
        ScanRigError
            When recomputing the rig fails (the last good rig is kept).
        """
        self._check_name(name)
        p = np.asarray(xyz, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise LandmarkError(f"landmark position must be 3 finite numbers, got {xyz!r}")
        if not internal:
            p = self._model.frame.to_internal(p)
        new = Landmark(self._model.closest_surface_point(p), "manual", 1.0)
        old = self._landmarks.get(name)
        verb = "move" if old is not None else "place"
        pairs = self._proposed({name: new}) if old is None else {name: new}
        cmd = SetLandmarks(old=tuple((n, self._landmarks.get(n)) for n in pairs),
                           new=tuple(pairs.items()), drag_id=drag_id, label=f"{verb} {name}")
        return self._do(cmd)

    def propose_arms(self) -> Change | None:
        """Propose again the arms detection missed, from their armpits and fingertips placed.

        One undo step.  Placing the armpit and fingertip of an arm detection could not find
        proposes the rest of that arm (:meth:`move_landmark`).  Once the rig exists, moving
        them moves only what reads them, so that a drag's steps detect nothing; the window
        calls this when such a drag ends.  It is also how an arm proposed with no operator
        (a ``rig.json`` whose QA says ``arm_proposed``) is mended: the armpit and fingertip
        placed, the arm's detected landmarks follow them.

        Returns
        -------
        Change or None
            What the edit recomputed; None where no arm detection missed has both its
            armpit and fingertip placed, or where its proposal is what is there already.
            Landmarks placed by hand are never moved.
        """
        placed = _placed(self._landmarks)
        sides = hinted_arms(self._model, placed)
        if not sides:
            return None
        pairs = self._proposal_changes(
            placed, only=frozenset(f"{s}_{a}" for s in sides for a in ARM_LANDMARKS))
        if not pairs:
            return None
        return self._do(SetLandmarks(old=tuple((n, self._landmarks.get(n)) for n in pairs),
                                     new=tuple(pairs.items()),
                                     label=f"propose the {' and '.join(sides)} arm"
                                           f"{'s' if len(sides) > 1 else ''}"))

    def propose_unseen_arms(self) -> Change | None:
        """Propose the missing arms as a rig made with no operator has them (one undo step).

        The arms are :attr:`unproposed_arms`.  ``scanrig rig`` proposes an arm that nothing
        sees leave the trunk from an armpit at the trunk's share, at low confidence, and its
        QA warns on it (:func:`~scanrig.rigging.pipeline.propose_landmarks`'
        ``unseen_arms``).  The window leaves such an arm missing for two clicks; this gives
        the operator that proposal instead, to check and mend (dragging its armpit and
        fingertip finds the rest of the arm from them again: :meth:`propose_arms`).  The
        landmarks that read the armpits (neck, waist) follow, where detection placed them.
        From then on in this session a reset of such an arm's landmark goes back to the
        proposal, as in a session opened on ``scanrig rig``'s rig.json, and :meth:`edits`
        says the arm was proposed (a restore proposes it again).

        Returns
        -------
        Change or None
            What the edit recomputed; None where no arm is missing whole
            (:attr:`unproposed_arms`), or detection has no proposal for it.  Landmarks
            placed by hand are never moved.
        """
        sides = self.unproposed_arms
        if not sides:
            return None
        pairs = self._unseen_arm_changes(self._landmarks, sides)
        if not any(n.startswith(f"{s}_") for s in sides for n in pairs):
            return None
        return self._asking_arms(True, lambda: self._do(SetLandmarks(
            old=tuple((n, self._landmarks.get(n)) for n in pairs), new=tuple(pairs.items()),
            label=f"propose the {' and '.join(sides)} arm{'s' if len(sides) > 1 else ''}")))

    def reset_landmark(self, name: str) -> Change:
        """Put a landmark back at its automatic position (one undo step).

        Parameters
        ----------
        name : str
            A name in LANDMARK_NAMES; a landmark detection never found goes back to what
            it proposes from the placed landmarks, or to missing.  In a session on a rig
            whose arm was proposed with no operator (a ``rig.json`` made by ``scanrig
            rig``), that arm's landmarks go back to its proposal, made again from the
            landmarks placed since.

        Returns
        -------
        Change
            What the edit recomputed.

        Raises
        ------
        LandmarkError
            For an unknown name.
        """
        self._check_name(name)
        # detection's own position, or what it proposes from the placed landmarks (an arm
        # found from its placed armpit and fingertip: propose_landmarks), or, in a session
        # on a rig made with no operator, the arm it proposed unseen (as it was made)
        placed = _placed({n: lm for n, lm in self._landmarks.items() if n != name})
        auto = propose_landmarks(self._model, placed, unseen_arms=self._unseen_arms).get(name)
        cmd = SetLandmarks(old=((name, self._landmarks.get(name)),), new=((name, auto),),
                           label=f"reset {name}")
        return self._do(cmd)

    def set_landmarks(self, positions: Mapping[str, ArrayLike], *, internal: bool = False,
                      propose_arms: tuple[str, ...] = ()) -> Change:
        """Set several landmarks as manual, in one undo step (e.g. imported from a file).

        Parameters
        ----------
        positions : mapping of str to (3,) float64
            Name -> position (snapped onto the surface): the scan's frame and units, or the
            internal frame with ``internal``.
        internal : bool
            Whether the positions are in the internal frame.
        propose_arms : tuple of str
            Sides whose arm, where it is then still missing whole, is proposed in the same
            step as :meth:`propose_unseen_arms` proposes it (an autosave's
            ``proposed_arms``).

        Returns
        -------
        Change
            What the edit recomputed.

        Raises
        ------
        LandmarkError
            For an unknown name.
        """
        new = {}
        for name, xyz in positions.items():
            self._check_name(name)
            p = np.asarray(xyz, dtype=np.float64)
            if not internal:
                p = self._model.frame.to_internal(p)
            new[name] = Landmark(self._model.closest_surface_point(p), "manual", 1.0)
        pairs = self._proposed(new)
        after = {**self._landmarks, **pairs}
        sides = tuple(side for side in self._unproposed_in(after) if side in propose_arms)
        if sides:
            pairs.update(self._unseen_arm_changes(after, sides, skip=frozenset(pairs)))
        return self._asking_arms(bool(sides), lambda: self._do(SetLandmarks(
            old=tuple((n, self._landmarks.get(n)) for n in pairs), new=tuple(pairs.items()),
            label="set landmarks")))

    def _unproposed_in(self, landmarks: Mapping[str, Landmark]) -> tuple[str, ...]:
        """:attr:`unproposed_arms` of the given landmarks."""
        return tuple(side for side in ("left", "right")
                     if f"{side}_elbow" in self._model.missing
                     and not any(f"{side}_{a}" in landmarks for a in ARM_LANDMARKS))

    def _unseen_arm_changes(self, landmarks: Mapping[str, Landmark], sides: tuple[str, ...],
                            *, skip: frozenset = frozenset()) -> dict[str, Landmark]:
        """What detection proposes, from the landmarks placed in ``landmarks``, for the
        arms of ``sides`` that nothing sees leave the trunk (and what reads their armpits):
        :meth:`_proposal_changes` with ``unseen_arms``, less the names in ``skip`` and the
        landmarks of the other arms still missing whole (proposed only when asked)."""
        other = frozenset(f"{sd}_{a}" for sd in self._unproposed_in(landmarks)
                          if sd not in sides for a in ARM_LANDMARKS)
        return self._proposal_changes(_placed(landmarks), skip=skip | other, unseen_arms=True)

    def _asking_arms(self, asked: bool, do: Callable[[], Change]) -> Change:
        """``do()``, with the session proposing the arms nothing sees from then on when
        ``asked`` (a reset goes back to such a proposal, and an autosave says so); as it
        was if ``do`` fails."""
        if not asked:
            return do()
        was = (self._unseen_arms, self._asked_arms)
        self._unseen_arms = self._asked_arms = True
        try:
            return do()
        except ScanRigError:
            self._unseen_arms, self._asked_arms = was
            raise

    def _do(self, cmd) -> Change:
        change = cmd.apply(self)            # raises before touching the state on failure
        self._stack.push(cmd)
        self._emit(change)
        return change

    def undo(self) -> Change | None:
        """Revert the last edit.

        Returns
        -------
        Change or None
            What undoing it did; None when there is nothing to undo.

        Raises
        ------
        ScanRigError
            When recomputing fails; the stack and the state stay as they were.
        """
        return self._replay(self._stack.pop_undo, "revert", self._stack.restore_undo)

    def redo(self) -> Change | None:
        """Apply the last undone edit again.

        Returns
        -------
        Change or None
            What redoing it did; None when there is nothing to redo.

        Raises
        ------
        ScanRigError
            When recomputing fails; the stack and the state stay as they were.
        """
        return self._replay(self._stack.pop_redo, "apply", self._stack.restore_redo)

    def _replay(self, pop, method: str, restore) -> Change | None:
        cmd = pop()
        if cmd is None:
            return None
        try:
            change = getattr(cmd, method)(self)
        except ScanRigError:
            restore(cmd)                     # the stack stays as it was, like the state
            raise
        self._emit(change)
        return change

    def apply_landmarks(self, lms: Mapping[str, Landmark | None]) -> Change:
        """Set (or unplace) landmarks and recompute what depends on them.

        The state changes only on success.  This is what the commands call; scripts use
        :meth:`move_landmark` and :meth:`set_landmarks`, which go on the undo stack.  The
        weights of the regions an edit touches are left for :attr:`rig`.

        Parameters
        ----------
        lms : mapping of str to Landmark or None
            Name -> new landmark (internal frame), or None to unplace it.

        Returns
        -------
        Change
            What was recomputed, which landmarks changed, which joints moved.

        Raises
        ------
        ScanRigError
            When recomputing the rig fails (one line; the last good rig is kept).
        """
        t0 = time.perf_counter()
        cur = self._landmarks

        def same(a: Landmark | None, b: Landmark | None) -> bool:
            if a is None or b is None:
                return a is b
            return np.array_equal(a.position, b.position) and a.source == b.source

        merged = dict(cur)
        for n, l in lms.items():
            if l is None:
                merged.pop(n, None)
            else:
                merged[n] = l
        # the detected landmarks that read an edited one follow it (follow_placed)
        merged = follow_placed(self._model, merged, frozenset(lms),
                               unseen_arms=self._unseen_arms)
        changed = frozenset(n for n in set(merged) | set(cur)
                            if not same(merged.get(n), cur.get(n)))
        old_state = self._state
        try:
            if missing_landmarks(merged):
                state, recomputed, moved = None, frozenset({"landmarks"}), frozenset()
            elif old_state is None:
                state, recomputed, moved = solve_rig(self._model, merged)
            else:
                state, recomputed, moved = solve_rig(self._model, merged, previous=old_state,
                                                     changed=changed, weights=False)
        except ScanRigError:
            raise                            # already one line for the user
        except (ValueError, IndexError, FloatingPointError, np.linalg.LinAlgError) as e:
            raise ScanRigError(f"recomputing the rig failed ({e.__class__.__name__}: {e}); "
                               "the last good rig is kept") from e
        if state is None or old_state is None:
            regions_changed = (state is None) != (old_state is None)
        else:
            regions_changed = not np.array_equal(state.simp_regions, old_state.simp_regions)
        self._landmarks = merged
        self._state = state
        self._rig = None                     # built (weights, QA) when first asked for
        return Change(recomputed=recomputed, landmarks=changed, joints=moved,
                      regions_changed=regions_changed, seconds=time.perf_counter() - t0)

    def _proposed(self, new: dict[str, Landmark]) -> dict[str, Landmark]:
        """Landmarks being placed, with what detection then proposes while there is no rig
        yet (:func:`~scanrig.rigging.pipeline.propose_landmarks`: an arm it could not
        find, from its placed armpit and fingertip): name -> the landmark for every name
        that changes, the placed ones as given, the detected ones where detection with the
        placed landmarks as hints moves or adds them.  Only ``new`` otherwise.  One command
        holds them all, so that undo takes the proposals back with the placement."""
        if self._state is not None:
            return new
        placed = _placed({**self._landmarks, **new})
        if not hinted_arms(self._model, placed):
            return new
        return {**new, **self._proposal_changes(placed, skip=frozenset(new))}

    def _proposal_changes(self, placed: Mapping[str, NDArray[np.float64]], *,
                          skip: frozenset = frozenset(), only: frozenset | None = None,
                          unseen_arms: bool = False) -> dict[str, Landmark]:
        """What detection proposes from the ``placed`` positions (and, with
        ``unseen_arms``, for the arms nothing sees leave the trunk) where that differs from
        the session's landmarks: name -> the proposed landmark, for the names not in
        ``skip`` (and in ``only``, when given) that are detection's or not there yet; a
        landmark placed by hand is never among them."""
        out = {}
        for n, lm in propose_landmarks(self._model, placed, unseen_arms=unseen_arms).items():
            cur = self._landmarks.get(n)
            if n in skip or (only is not None and n not in only) or \
                    (cur is not None and cur.source != "auto"):
                continue
            if cur is None or not np.array_equal(cur.position, lm.position):
                out[n] = lm
        return out

    # ------------------------------------------------------------------ autosave, save
    def edits(self) -> dict:
        """The manual landmarks as a JSON-able dict, for autosave.

        Returns
        -------
        dict
            ``{"scan": path, "sha256": ..., "landmarks": {name: {"position": [x, y, z]}}}``,
            positions in the scan's frame and units; with ``"proposed_arms": [side, ...]``
            for the arms :meth:`propose_unseen_arms` proposed in this session (their
            landmarks are detection's, made again on restore).
        """
        f = self._model.frame
        out = {"scan": str(self.scan_path), "sha256": self._model.sha256,
               "landmarks": {n: {"position": [float(x) for x in f.to_source(l.position)]}
                             for n, l in self._landmarks.items() if l.source == "manual"}}
        proposed = [side for side in ("left", "right") if self._asked_arms and
                    self._landmarks.get(f"{side}_armpit") is not None and
                    self._landmarks[f"{side}_armpit"].source == "auto" and
                    f"{side}_armpit" in self._model.missing]
        if proposed:
            out["proposed_arms"] = proposed
        return out

    def apply_edits(self, edits: Mapping) -> Change:
        """Restore an autosave made by :meth:`edits` (one undo step).

        Parameters
        ----------
        edits : mapping
            As :meth:`edits` returns it (anything else sets nothing).

        Returns
        -------
        Change
            What the edit recomputed.

        Raises
        ------
        LandmarkError
            For an unknown landmark name, or one without a position of 3 numbers.
        """
        lms = edits.get("landmarks", {}) if isinstance(edits, Mapping) else {}
        pos = {}
        for n, v in lms.items():
            self._check_name(n)
            p = v.get("position") if isinstance(v, Mapping) else None
            if not (isinstance(p, (list, tuple)) and len(p) == 3):
                raise LandmarkError(f"autosave landmark {n!r} has no position")
            pos[n] = np.asarray(p, dtype=np.float64)
        asked = edits.get("proposed_arms", ()) if isinstance(edits, Mapping) else ()
        sides = tuple(side for side in ("left", "right")
                      if isinstance(asked, (list, tuple)) and side in asked)
        return self.set_landmarks(pos, propose_arms=sides)

    def save(self, out_dir: str | Path | None = None, *, name: str | None = None
             ) -> dict[str, Path]:
        """Write the same files as ``scanrig rig`` (atomically) and mark the edits saved.

        Parameters
        ----------
        out_dir : str or Path, optional
            The folder; beside the scan by default.
        name : str, optional
            The files' stem; the scan's by default.

        Returns
        -------
        dict of str to Path
            The paths written, by kind (:func:`scanrig.io.outputs.save_outputs`).

        Raises
        ------
        LandmarkError
            While landmarks are missing (see :meth:`save_landmarks`).
        """
        if self.rig is None:
            raise LandmarkError("cannot save the rig yet: place the missing landmarks "
                                f"{', '.join(self.missing)} first")
        from scanrig.io.outputs import save_outputs  # the exporters, loaded when writing

        out = Path(out_dir) if out_dir is not None else self.scan_path.parent
        paths = save_outputs(self.rig, out, name=name or scan_stem(self.scan_path))
        self.rig_path = paths["rig"]
        self._clean_top = self._stack.top
        return paths

    def save_landmarks(self, out_dir: str | Path | None = None, *, name: str | None = None
                       ) -> Path:
        """Write the placed landmarks (complete or not) and mark the edits saved.

        The file is ``NAME.mrk.json`` (3D Slicer markups, the scan's frame and units;
        atomic): ``scanrig rig SCAN --landmarks NAME.mrk.json`` or the window reads it back.

        Parameters
        ----------
        out_dir : str or Path, optional
            The folder; beside the scan by default.
        name : str, optional
            The file's stem; the scan's by default.

        Returns
        -------
        Path
            The path written.
        """
        from scanrig.io.markups import write_markups
        out = Path(out_dir) if out_dir is not None else self.scan_path.parent
        stem = name or scan_stem(self.scan_path)
        path = out / f"{stem}.mrk.json"
        write_markups(path, self.landmarks, units=self.units, name=stem)
        self._clean_top = self._stack.top
        return path
