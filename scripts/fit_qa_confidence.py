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
- the warning cut, to paste into ``scanrig.rigging.qa.ERROR_PROBABILITY``, chosen on the
  training part alone by a stated rule (choose_cut: of the cuts at which the confidence
  warnings warn at most 10 % of the training good rigs, the one whose training bad rigs are
  warned most often, then the fewest false alarms, then the lowest), with the table it was
  chosen from;
- the rig-level recall and false alarms of the QA with those coefficients and that cut (a
  rig is warned when a shape check fires or one of its own detected landmarks' P(error)
  exceeds the cut), on the training part and the held-out part separately.

These two commands alone refit after a change to detection; paste the two printed values
and rerun eval_qa.py to see the QA as shipped.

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
#: issue 9's rig classes: bad when an evaluated joint is this far off (mm), good when every
#: joint is under GOOD_MM
BAD_MM, GOOD_MM = 50.0, 25.0
#: the warning cut's rule: of the cuts in CUTS at which the confidence warnings alone warn at
#: most this share of the training part's good rigs (issue 9: at most 10 % of good rigs),
#: the one that warns the most training bad rigs (recall first), then the fewest good ones,
#: then the lowest (choose_cut)
MAX_FALSE_ALARM = 0.10
CUTS = np.round(np.arange(0.05, 0.951, 0.05), 2)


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


def rig_rates(rigs: list[dict], warned_by_p: dict[int, bool], split: str | None) -> str:
    """Recall on the bad rigs and false alarms on the good ones of one split, with the shape
    checks' warnings as they were and the confidence warnings from the fitted model (every
    split when ``split`` is None)."""
    bad = good = bad_w = good_w = 0
    for r, o in enumerate(rigs):
        if split is not None and o["split"] != split:
            continue
        shape = any(w["code"] not in ("low_confidence", "missing_landmarks")
                    for w in o["warnings"])
        missing = any(w["code"] == "missing_landmarks" for w in o["warnings"])
        warned = shape or missing or warned_by_p.get(r, False)
        is_bad = o["eval_max"] >= BAD_MM
        is_good = o["all_max"] < GOOD_MM
        bad += is_bad
        bad_w += is_bad and warned
        good += is_good
        good_w += is_good and warned
    return (f"bad rigs warned {bad_w} of {bad} ({bad_w / max(bad, 1):.0%}), good rigs warned "
            f"{good_w} of {good} ({good_w / max(good, 1):.0%})")


def probabilities(params: np.ndarray, evidence: dict[str, dict], kinds: tuple[str, ...]
                  ) -> np.ndarray:
    """The model's P(error) for one rig's evidence rows (landmark -> {column: value})."""
    from scanrig.rigging.qa import EVIDENCE
    if not evidence:
        return np.zeros(0)
    X = np.array([[e[col] for col in EVIDENCE] for e in evidence.values()], float)
    K = np.array([kinds.index(kind_of(n)) for n in evidence], int)
    return 1.0 / (1.0 + np.exp(-logits(params, X, K, len(kinds))))


def _shape_warned(o: dict) -> bool:
    return any(w["code"] != "low_confidence" for w in o["warnings"])


def cross_validated(rigs: list[dict], X: np.ndarray, K: np.ndarray, y: np.ndarray,
                    split: np.ndarray, rig: np.ndarray, kinds: tuple[str, ...]
                    ) -> dict[int, dict[str, float]]:
    """Each training rig's P(error) per detected landmark from a model fitted on the other
    training scans (leave one source scan out): what the model says of a scan it has not
    seen, estimated from the training part alone."""
    train = split == "train"
    source = np.array([rigs[r]["source"] for r in rig])
    out: dict[int, dict[str, float]] = {}
    for left_out in sorted(set(source[train])):
        fit_rows = train & (source != left_out)
        params = fit(X[fit_rows], K[fit_rows], y[fit_rows], len(kinds))
        for r, o in enumerate(rigs):
            if o["split"] == "train" and o["source"] == left_out:
                out[r] = dict(zip(o["evidence"], probabilities(params, o["evidence"], kinds)))
    return out


def choose_cut(rigs: list[dict], probs: dict[int, dict[str, float]]
               ) -> tuple[float, list[tuple[float, float, float]]]:
    """The warning cut, from the rigs in ``probs`` (the training rigs, with their
    left-one-scan-out probabilities).

    A cut is admissible when the good rigs (every joint under GOOD_MM) that carry a
    confidence warning (a landmark's P above the cut) are at most MAX_FALSE_ALARM of the good
    ones with detected landmarks (an operator's rig has none to warn about).  Of the
    admissible cuts, the one whose bad rigs (an evaluated joint BAD_MM or more off) are
    warned most often, with the shape checks' warnings counted (issue 9: every bad rig
    warned comes first); of those, the one with the fewest such false alarms; of those, the
    lowest.  A lower cut that warns no more bad rigs only adds false alarms.  The highest
    cut when none is admissible.  Returns the cut and, per cut, (cut, that false-alarm
    rate, that recall)."""
    good = [r for r in probs if rigs[r]["all_max"] < GOOD_MM and probs[r]]
    bad = [r for r in probs if rigs[r]["eval_max"] >= BAD_MM]
    table = []
    for c in CUTS:
        fa = sum(any(v > c for v in probs[r].values()) for r in good) / max(len(good), 1)
        rec = sum(_shape_warned(rigs[r]) or any(v > c for v in probs[r].values())
                  for r in bad) / max(len(bad), 1)
        table.append((float(c), fa, rec))
    ok = [(-rec, fa, c) for c, fa, rec in table if fa <= MAX_FALSE_ALARM]
    return (min(ok)[2] if ok else float(CUTS[-1])), table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rigs", type=Path, help="scripts/eval_qa.py --json output")
    args = ap.parse_args(argv)
    from scanrig.rigging.qa import EVIDENCE, LANDMARK_JOINT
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
    # every rig's own detected landmarks (a broken rig's moved landmark is manual and has
    # none; its other landmarks' evidence follows its own joints)
    probs = [{n: float(v) for n, v in zip(o["evidence"], probabilities(
        params, o["evidence"], kinds))} for o in rigs]
    cv = cross_validated(rigs, X, K, y, split, rig, kinds)
    cut, table = choose_cut(rigs, cv)
    print(f"\nthe warning cut, chosen on the training part alone: of the P (of "
          f"{CUTS[0]:.2f}-{CUTS[-1]:.2f} in steps of {CUTS[1] - CUTS[0]:.2f}) at which, with each "
          f"training scan's P from a fit on the other nine, the confidence warnings warn at "
          f"most {MAX_FALSE_ALARM:.0%} of its good detected rigs, the one that warns most of "
          f"its bad rigs, then the fewest good ones, then the lowest:")
    for c, fa, rec in table:
        print(f"  P > {c:.2f}: confidence warnings on {fa:.0%} of those good rigs; "
              f"their bad rigs warned (with the shape checks) {rec:.0%}")
    print(f"\nERROR_PROBABILITY = {cut:.2f}")
    print(f"\nper kind, held out: wrong landmarks flagged / right ones flagged (P > {cut:.2f}):")
    for i, kind in enumerate(kinds):
        m = (~train) & (K == i)
        flag = p[m] > cut
        print(f"  {kind:9s} {int((flag & y[m]).sum())}/{int(y[m].sum())}   "
              f"{int((flag & ~y[m]).sum())}/{int((~y[m]).sum())}")
    warned_by_p = {r: any(v > cut for v in pr.values()) for r, pr in enumerate(probs)}
    print("\nrigs, with these coefficients, this cut and the shape checks as run:")
    for part in ("train", "test"):
        print(f"  {'training' if part == 'train' else 'held-out'} part: "
              f"{rig_rates(rigs, warned_by_p, part)}")
    print(f"  all rigs: {rig_rates(rigs, warned_by_p, None)}")
    missed = [f"{o['name']} ({o['kind']}): {max(o['errors'], key=o['errors'].get)} "
              f"{o['eval_max']:.0f} mm" for r, o in enumerate(rigs)
              if o["eval_max"] >= BAD_MM and not _shape_warned(o) and not warned_by_p[r]]
    print("  bad rigs still not warned:", "; ".join(missed) or "none")
    return 0


if __name__ == "__main__":
    sys.exit(main())
