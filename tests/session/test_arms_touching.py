"""Issue 10 on the scan whose arms the mesh joins to the trunk past the elbow
(../shared/scans/female_arms_touching): the trunk's sides below the armpits stay trunk, and
dragging an armpit (which bounds that rule) still gives the full solve's rig."""
import json

import numpy as np
import pytest
from helpers import SHARED_SCANS, needs_shared, open_session_copy, undo_all_after

from scanrig.rigging.pipeline import solve_rig
from scanrig.skeleton_def import JOINT_INDEX

SCAN = SHARED_SCANS / "female_arms_touching.ply"
ARM = [JOINT_INDEX[f"{s}_{p}"] for s in ("left", "right") for p in ("upperarm", "lowerarm", "hand")]


@pytest.fixture(scope="module")
def opened(tmp_path_factory):
    if not SCAN.exists():
        pytest.skip(f"no {SCAN}")
    return open_session_copy(tmp_path_factory, SCAN)


@pytest.fixture
def session(opened):
    """The module's session, with every edit undone afterwards."""
    yield from undo_all_after(opened)


def _trunk_to_arm(session) -> float:
    """The share of the reference's trunk vertices in the rig's arm regions."""
    truth = json.loads(SCAN.with_name(SCAN.stem + ".truth.json").read_text())
    labels = np.load(SCAN.with_name(SCAN.stem + ".labels.npy"))
    trunk = np.isin(labels, [truth["regions"].index(r)
                             for r in ("torso_upper", "torso_lower", "pelvis")])
    return float(np.isin(session.vertex_regions[trunk], ARM).mean())


@needs_shared
def test_the_trunks_sides_are_not_the_arms(session):
    """Before the rule in rigging.parts 19.3 % of the reference trunk was in the arm
    regions (the sides from the armpits to the hips); with it 9.4 %, the rest at and above
    the armpits, where the shoulder planes decide."""
    assert _trunk_to_arm(session) < 0.12


@needs_shared
@pytest.mark.parametrize("dy", [-0.04, 0.03])
def test_dragging_an_armpit_equals_a_full_solve(session, dy):
    p = session.landmark_info["left_armpit"].position
    session.move_landmark("left_armpit", p + [0.0, dy, 0.0], internal=True)
    full, _, _ = solve_rig(session.model, session.landmark_info)
    np.testing.assert_allclose(full.joints, session.rig.joints, atol=1e-12)
    assert np.array_equal(full.skin.region, session.rig.skin.region)
    np.testing.assert_allclose(full.skin.weights, session.rig.skin.weights, atol=1e-6)
