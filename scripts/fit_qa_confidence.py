#!/usr/bin/env python3
"""Fit the QA's calibrated landmark confidences: P(joint error > 30 mm | evidence).

    python3 scripts/eval_qa.py --json /tmp/qa_rigs.json      # rigs every scan (minutes)
    python3 scripts/fit_qa_confidence.py /tmp/qa_rigs.json

For every landmark that detection placed (``source == "auto"``) and that places a joint
(``scanrig.rigging.qa.LANDMARK_JOINT``), on every rig ``eval_qa.py`` made by detection, the row is
``scanrig.rigging.qa.landmark_evidence`` (detection's own confidence as log-odds, how unusual the
body segment its height depends on is) and the
label is whether that joint is more than ERROR_MM from its reference.  A logistic regression
(maximum likelihood with a weak ridge, scipy's L-BFGS) is fitted on the rigs of the TRAIN
scans only, and the script prints:

- the coefficients, to paste into ``scanrig.rigging.qa.CONFIDENCE_COEFFICIENTS``;
- the landmark-level calibration on the training rows and on the held-out rows (every
  other scan), separately: mean predicted against observed error rate per band;
- the rig-level recall and false alarms of the QA with those coefficients (a rig is warned
  when a shape check fires or a landmark's P(error) exceeds qa.ERROR_PROBABILITY), on the
  training part and the held-out part separately.

The split is by source scan: a held-out variant belongs with the scan it was made from.
TRAIN is every other scan of each table of ../shared/scans's README, in its order (five of
the ten plain scans, five of the ten with real-scanner traits); everything else (the other
ten, the bundled sample, and every variant of those) is held out.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

#: the fit's scans: every other row of each table in ../shared/scans's README
TRAIN_SOURCES: frozenset[str] = frozenset({
    # plain: adult_male, child, tall_muscular_tpose, male_floor_outliers_yaw30, adult_male_dense
    "adult_male", "child", "tall_muscular_tpose", "male_floor_outliers_yaw30",
    "adult_male_dense",
    # with real-scanner traits
    "heavy_female_thighs_touch", "female_in_parts_30k", "long_legs_short_torso",
    "female_arms_touching", "short_adult",
})
#: a landmark's joint this far off (mm) counts as an error of the landmark
ERROR_MM = 30.0
#: ridge on the slopes (not the bias): a prior of unit-scale coefficients
RIDGE = 1e-2


def split_of(source: str) -> str:
    """"train" for a rig made from a TRAIN scan, else "test"."""
    return "train" if source in TRAIN_SOURCES else "test"


def kind_of(name: str) -> str:
    """The landmark's kind: its name without the side."""
    side, _, base = name.partition("_")
    return base if side in ("left", "right") else name


def rows(rigs: list[dict], kinds: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    """(X (n, e), kind index (n,), label (n,) bool, split (n,) str, rig index (n,)) of every
    detected landmark of every rig made by detection; a broken rig repeats its detected rig's
    landmarks, so only the rigs of kind "auto..." give rows."""
    from scanrig.rigging.qa import EVIDENCE, LANDMARK_JOINT
    X, K, y, split, rig = [], [], [], [], []
    for r, o in enumerate(rigs):
        if not o["kind"].startswith("auto"):
            continue
        for name, e in o["evidence"].items():
            err = o["errors"].get(LANDMARK_JOINT[name])
            if err is None:
                continue
            X.append([e[col] for col in EVIDENCE])
            K.append(kinds.index(kind_of(name)))
            y.append(err > ERROR_MM)
            split.append(o["split"])
            rig.append(r)
    return (np.array(X, float), np.array(K, int), np.array(y, bool), np.array(split),
            np.array(rig, int))


def logits(params: np.ndarray, X: np.ndarray, K: np.ndarray, n_kinds: int) -> np.ndarray:
    """The model's log-odds: shared weights on every column, plus for each landmark kind its
    own offset to the bias and to the detector's log-odds (shrunk to 0 by the ridge)."""
    e = X.shape[1]
    w = params[:e]
    delta = params[e:].reshape(n_kinds, 2)
    return X @ w + delta[K, 0] + delta[K, 1] * X[:, 1]


def fit(X: np.ndarray, K: np.ndarray, y: np.ndarray, n_kinds: int) -> np.ndarray:
    """Maximum-likelihood logistic regression with a ridge (RIDGE x n on the slopes and the
    kinds' offsets, none on the shared bias)."""
    e = X.shape[1]
    n = len(y)
    t = y.astype(float)
    pen = np.r_[0.0, np.full(e - 1, RIDGE), np.full(2 * n_kinds, RIDGE)] * n

    def loss(p: np.ndarray) -> tuple[float, np.ndarray]:
        z = logits(p, X, K, n_kinds)
        nll = float(np.sum(np.logaddexp(0.0, z) - t * z))
        r = 1.0 / (1.0 + np.exp(-z)) - t
        g = np.r_[X.T @ r, np.zeros(2 * n_kinds)]
        gd = np.zeros((n_kinds, 2))
        np.add.at(gd[:, 0], K, r)
        np.add.at(gd[:, 1], K, r * X[:, 1])
        g[e:] = gd.ravel()
        return nll + 0.5 * float(pen @ p ** 2), g + pen * p

    res = minimize(loss, np.zeros(e + 2 * n_kinds), jac=True, method="L-BFGS-B")
    return res.x


def calibration(p: np.ndarray, y: np.ndarray, title: str) -> None:
    print(f"  {title}: {len(y)} landmarks, {int(y.sum())} with their joint > {ERROR_MM:.0f} mm")
    for lo, hi in ((0.0, 0.1), (0.1, 0.3), (0.3, 0.5), (0.5, 0.7), (0.7, 1.01)):
        m = (p >= lo) & (p < hi)
        if m.any():
            print(f"    P {lo:.1f}-{min(hi, 1):.1f}: {int(m.sum()):4d} landmarks, mean P "
                  f"{p[m].mean():.2f}, observed {y[m].mean():.2f}")
    if y.any() and (~y).any():
        # rank statistic: the chance a wrong landmark scores above a right one
        order = np.argsort(np.argsort(p))
        auc = (order[y].sum() - y.sum() * (y.sum() - 1) / 2) / (y.sum() * (~y).sum())
        print(f"    AUC {auc:.2f}")


def rig_rates(rigs: list[dict], warned_by_p: dict[int, bool], split: str) -> str:
    """Recall on the bad rigs and false alarms on the good ones of one split, with the shape
    checks' warnings as they were and the confidence warnings from the fitted model."""
    bad = good = bad_w = good_w = 0
    for r, o in enumerate(rigs):
        if o["split"] != split:
            continue
        shape = any(w["code"] not in ("low_confidence", "missing_landmarks")
                    for w in o["warnings"])
        missing = any(w["code"] == "missing_landmarks" for w in o["warnings"])
        warned = shape or missing or warned_by_p.get(r, False)
        is_bad = o["eval_max"] >= 50.0
        is_good = o["all_max"] < 25.0
        bad += is_bad
        bad_w += is_bad and warned
        good += is_good
        good_w += is_good and warned
    return (f"bad rigs warned {bad_w} of {bad} ({bad_w / max(bad, 1):.0%}), good rigs warned "
            f"{good_w} of {good} ({good_w / max(good, 1):.0%})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rigs", type=Path, help="scripts/eval_qa.py --json output")
    args = ap.parse_args(argv)
    from scanrig.rigging.qa import ERROR_PROBABILITY, EVIDENCE, LANDMARK_JOINT
    rigs = json.loads(args.rigs.read_text())["rigs"]
    kinds = tuple(sorted({kind_of(n) for n in LANDMARK_JOINT}))
    X, K, y, split, rig = rows(rigs, kinds)
    train = split == "train"
    print(f"training rows: {int(train.sum())} detected landmarks of "
          f"{len(set(rig[train]))} detected rigs of the TRAIN scans; held out: "
          f"{int((~train).sum())} of {len(set(rig[~train]))} rigs")
    params = fit(X[train], K[train], y[train], len(kinds))
    e = len(EVIDENCE)
    print("\nCONFIDENCE_COEFFICIENTS = {")
    print(f"    \"shared\": ({', '.join(f'{v:.3f}' for v in params[:e])}),"
          f"   # {', '.join(EVIDENCE)}")
    delta = params[e:].reshape(len(kinds), 2)
    for kind, (b, s) in zip(kinds, delta):
        print(f"    \"{kind}\": ({b:.3f}, {s:.3f}),")
    print("}   # per kind: offsets to the bias and to the detector_logit weight\n")
    p = 1.0 / (1.0 + np.exp(-logits(params, X, K, len(kinds))))
    print("landmark-level calibration (P = the fitted probability of a joint error):")
    calibration(p[train], y[train], "training rows")
    calibration(p[~train], y[~train], "held-out rows")
    print("\nper kind, held out: wrong landmarks flagged / right ones flagged "
          f"(P > {ERROR_PROBABILITY}):")
    for i, kind in enumerate(kinds):
        m = (~train) & (K == i)
        flag = p[m] > ERROR_PROBABILITY
        print(f"  {kind:9s} {int((flag & y[m]).sum())}/{int(y[m].sum())}   "
              f"{int((flag & ~y[m]).sum())}/{int((~y[m]).sum())}")
    # a detected rig's landmarks are also its broken rigs' (only the moved one changes, to a
    # manual landmark with no confidence warning)
    flagged_auto: dict[str, set[str]] = {o["name"]: set() for o in rigs
                                         if o["kind"].startswith("auto")}
    idx = 0
    for r, o in enumerate(rigs):
        if not o["kind"].startswith("auto"):
            continue
        for name in o["evidence"]:
            if o["errors"].get(LANDMARK_JOINT[name]) is None:
                continue
            if p[idx] > ERROR_PROBABILITY:
                flagged_auto[o["name"]].add(name)
            idx += 1
    warned_by_p: dict[int, bool] = {}
    for r, o in enumerate(rigs):
        if o["kind"].startswith("auto"):
            warned_by_p[r] = bool(flagged_auto[o["name"]])
        elif o["kind"].startswith("broken"):
            moved = o["kind"].split()[1]
            warned_by_p[r] = bool(flagged_auto.get(o["name"], set()) - {moved})
    print("\nrigs, with these coefficients and the shape checks as run:")
    for part in ("train", "test"):
        print(f"  {'training' if part == 'train' else 'held-out'} part: "
              f"{rig_rates(rigs, warned_by_p, part)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
